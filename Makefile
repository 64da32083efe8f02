# Set-up and the two entry points of README.md. Everything lands in .venv.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.tiptrack-installed

.PHONY: setup browser demo test weights

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU build of torch first, deliberately: a bare requirement pulls a CUDA build.
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[test]'
	touch $@

setup: $(STAMP)

# Debian's Chromium for the browser tests (Playwright drives it; nothing is downloaded at run time).
browser:
	@command -v chromium >/dev/null 2>&1 || { apt-get update -q && apt-get install -y -q chromium; }

demo: setup
	$(VENV)/bin/tiptrack demo

test: setup browser
	$(PY) -m pytest -q

# Reproduce the shipped weights (tracker/weights/default.pt): about 50 minutes on 2 CPU cores. They are
# the mean of the weights of four fine-tunes (seeds 10-13, 128 new synthetic runs each, 5 epochs at a
# tenth of the learning rate) of one network: training seed 2 on 128 synthetic runs, which the release
# before chose among seeds 2, 3, 5 and 6 of that recipe (each alone, the fewest failures on seeds
# 9700-9747), released on its own first (runs/n128-s2/parent.pt: the weights shipped at stop 25,
# siamese-light-37874ebf9add, the same state dict). Each fine-tune trains on one thread, so two run at
# a time; each is deterministic, so the order does not matter.
# The shipped network learnt the synthetic labels of before stop 37, half a pixel up and left of the tip
# (train.label_offset_px=0.5; the tracker answers in pixel corners all the same). Trained on the corrected
# labels (the default, 0), the same recipe failed more frames (tracker/weights/HISTORY.md, stop 37).
FINE_TUNES := 10 11 12 13
LABELS := --config train.label_offset_px=0.5
weights: setup
	$(PY) -m app train --out runs/n128-s2 --synthetic 128 --epochs 20 --seed 2 $(LABELS) --no-progress
	$(PY) -m tracker.release --run runs/n128-s2 --out runs/n128-s2/parent.pt
	printf '%s\n' $(FINE_TUNES) | xargs -P 2 -I '{}' $(PY) -m app train --out 'runs/ft-s{}' \
	  --init runs/n128-s2/parent.pt --synthetic 128 --epochs 5 --seed '{}' --config train.lr=0.002 $(LABELS) --no-progress
	$(PY) -m tracker.release --average $(foreach n,$(FINE_TUNES),--run runs/ft-s$(n))
