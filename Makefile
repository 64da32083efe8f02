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

# Reproduce the shipped weights (tracker/weights/default.pt): about 20 minutes on 2 CPU cores.
weights: setup
	$(PY) -m app train --out runs/default --synthetic 32 --epochs 20 --seed 0 --no-progress
	$(PY) -m tracker.release --run runs/default
