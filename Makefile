# Two commands for a fresh machine: `make demo` (render the Petal fold comparisons, without and with
# contact) and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-slow test-all bench system-libs clean

# Both renders in one command: each scene is one process on its own core (renders/<stem>.mp4 and its
# report, as `origami-anim render FILE` writes them), forked from one that has imported what both
# need.
DEMO_SCENES := keyframes/petal_fold.yaml keyframes/petal_fold_contact.yaml

demo: $(STAMP) system-libs
	$(VENV)/bin/origami-anim batch --render $(DEMO_SCENES)
	@echo
	@echo "next: .venv/bin/origami-anim render keyframes/petal_fold.yaml --only corrected --title"
	@echo "      (or '. .venv/bin/activate' once, then plain 'origami-anim --help')"

test: $(STAMP) system-libs
	$(PY) -m pytest -q -n 2 -m "not slow"

# The slow marks alone (full stress grid, real renders, SIGINT renders, multi-process runs):
# `make test` then `make test-slow` is `make test-all`, as CI runs it.
test-slow: $(STAMP) system-libs
	$(PY) -m pytest -q -n 2 -m slow

test-all: $(STAMP) system-libs
	$(PY) -m pytest -q -n 2

bench: $(STAMP)
	$(VENV)/bin/origami-anim bench keyframes/petal_fold.yaml
	$(PY) benchmarks/scale.py

# The README's performance section and benchmarks/README.md's targets table, from the records the
# target benchmarks write (benchmarks/results/*.json); tests/test_perf_summary.py checks they agree.
.PHONY: perf-summary
perf-summary: $(STAMP)
	$(PY) benchmarks/summary.py

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

# EGL + Mesa for headless rendering: installed when missing and apt is usable, else named.
system-libs:
	@sh tools/ensure-system-libs.sh

clean:
	rm -rf $(VENV) build *.egg-info
