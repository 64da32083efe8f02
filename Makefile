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

# The recipe of the shipped weights (tracker/weights/default.pt, default.json): one training run on 128
# runs of the synthetic generator, all its families drawn, with the default photometric augmentation
# (about 30 minutes on 2 CPU cores), then the release fits the confidence on fresh generator runs and
# writes the card. Deterministic on one kind of CPU; history.json names the CPU it trained on.
# The evidence it was chosen on: python -m benchmarks.generalisation (docs/tracker.md).
weights: setup
	$(PY) -m app train --out runs/w1 --synthetic 128 --epochs 20 --seed 1 --no-progress
	$(PY) -m benchmarks.release --run runs/w1 --setting redetect_crops=2 --setting case_weight=0.5
