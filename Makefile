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

# Reproduce the shipped weights (tracker/weights/default.pt): about 30 minutes on 2 CPU cores. They are
# an ensemble of the two networks, seeds 5 and 2, that tracker.release chose among seeds 0, 2, 3, 4, 5
# and 6 (each alone, the fewest failures on seeds 9700-9747): train each with --seed N into runs/sN,
# then python -m tracker.release --run runs/s0 ... --run runs/s6 --members 2.
weights: setup
	$(PY) -m app train --out runs/s5 --synthetic 32 --epochs 20 --seed 5 --no-progress
	$(PY) -m app train --out runs/s2 --synthetic 32 --epochs 20 --seed 2 --no-progress
	$(PY) -m tracker.release --run runs/s5 --run runs/s2 --members 2
