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
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q

# The recipe of the shipped weights (tracker/weights/default.pt): about 100 minutes on 2 CPU cores. It is
# deterministic on one kind of CPU, and writes the shipped bits only on the kind that trained each step:
# steps 1-2 an Intel Xeon with AVX-512 (2026-12-17/18), step 3 an AMD EPYC with AVX-512 (2026-12-21). On
# another kind the numerical kernels round differently from the first epoch and it trains another network
# (docs/tracker.md, siamese-light-b29ee53f3f09); each run's history.json names the CPU it trained on.
# 1. Training seed 2 of the recipe on 128 synthetic runs, which the release before chose among seeds 2, 3,
#    5 and 6 (each alone, the fewest failures on seeds 9700-9747), released on its own
#    (runs/n128-s2/parent.pt: the weights shipped on 2026-12-17, siamese-light-37874ebf9add).
# 2. Four fine-tunes of it (seeds 10-13, 128 new synthetic runs each, 5 epochs at a tenth of the learning
#    rate), averaged (runs/g1/default.pt: the network shipped 2026-12-18 to 21). These two steps learn the
#    synthetic labels of before 2026-12-21, half a pixel up and left of the tip (train.label_offset_px=0.5):
#    trained on the corrected labels from the start, the recipe failed more frames (docs/tracker.md).
# 3. Four fine-tunes of that average on the corrected labels (seeds 26-29), averaged again: the shipped
#    network (siamese-light-b29ee53f3f09), which answers the tip in pixel corners unbiased.
# Each fine-tune trains on one thread, so two run at a time; each is deterministic, so the order does not
# matter.
FINE_TUNES := 10 11 12 13
CORNER_FINE_TUNES := 26 27 28 29
LABELS := --config train.label_offset_px=0.5
weights: setup
	$(PY) -m app train --out runs/n128-s2 --synthetic 128 --epochs 20 --seed 2 $(LABELS) --no-progress
	$(PY) -m benchmarks.release --run runs/n128-s2 --out runs/n128-s2/parent.pt
	printf '%s\n' $(FINE_TUNES) | xargs -P 2 -I '{}' $(PY) -m app train --out 'runs/ft-s{}' \
	  --init runs/n128-s2/parent.pt --synthetic 128 --epochs 5 --seed '{}' --config train.lr=0.002 $(LABELS) --no-progress
	$(PY) -m benchmarks.release --average $(foreach n,$(FINE_TUNES),--run runs/ft-s$(n)) --out runs/g1/default.pt
	printf '%s\n' $(CORNER_FINE_TUNES) | xargs -P 2 -I '{}' $(PY) -m app train --out 'runs/g2-s{}' \
	  --init runs/g1/default.pt --synthetic 128 --epochs 5 --seed '{}' --config train.lr=0.002 --no-progress
	$(PY) -m benchmarks.release --average $(foreach n,$(CORNER_FINE_TUNES),--run runs/g2-s$(n))
