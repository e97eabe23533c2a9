# make run   -- set up .venv (if needed) and run the pipeline on the bundled dataset
# make test  -- set up .venv (if needed) and run the test suite
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed-stamp
CORES  ?= 2

.PHONY: run test test-fast bench bench-quick system-deps browser test-system clean

# uv installs the same pinned packages as pip, in 30 s where pip takes 77 (both with empty
# caches, this machine); it compiles their bytecode, which pip does by default and which
# every job would redo otherwise. pip is the fallback.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	($(PY) -m pip install --quiet uv && \
	  $(VENV)/bin/uv pip install --quiet --python $(PY) --compile-bytecode -e '.[test]') || \
	  ($(PY) -m pip install --quiet --upgrade pip && $(PY) -m pip install --quiet -e '.[test]')
	touch $(STAMP)

# open3d needs libusb-1.0 from the system (Debian: libusb-1.0-0)
system-deps:
	@if ! ldconfig -p | grep -q 'libusb-1.0.so.0'; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && apt-get install -y -qq libusb-1.0-0) >/dev/null; \
	  else \
	    echo "open3d needs libusb-1.0: please run 'sudo apt-get install libusb-1.0-0'"; exit 1; \
	  fi; \
	fi

# the viewer's browser test drives a headless Chromium (Debian: chromium)
CHROMIUM ?= /usr/bin/chromium
browser:
	@if [ ! -x $(CHROMIUM) ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >/dev/null; \
	  else \
	    echo "the viewer's browser test needs Chromium: please run 'sudo apt-get install chromium'"; exit 1; \
	  fi; \
	fi

run: system-deps $(STAMP)
	$(VENV)/bin/snakemake --cores $(CORES)
	$(VENV)/bin/snakemake --cores $(CORES) --report results/report.html

# what the tests need from the system, in one apt-get: libusb-1.0 and Chromium
test-system:
	@pkgs=""; \
	ldconfig -p | grep -q 'libusb-1.0.so.0' || pkgs="$$pkgs libusb-1.0-0"; \
	[ -x $(CHROMIUM) ] || pkgs="$$pkgs chromium"; \
	if [ -n "$$pkgs" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$pkgs) >/dev/null; \
	  else \
	    echo "the tests need$$pkgs: please run 'sudo apt-get install$$pkgs'"; exit 1; \
	  fi; \
	fi

# two test processes, a test file in one of them (tests/conftest.py)
XDIST = -n $(CORES) --dist loadfile --no-loadscope-reorder

# the system packages and the venv are installed side by side
test:
	$(MAKE) -j2 test-system $(STAMP)
	$(PY) -m pytest $(XDIST)

test-fast: system-deps $(STAMP)
	$(PY) -m pytest $(XDIST) -m "not slow"

# every benchmarks/bench_*.py at full size; bench_dataset, which takes a dataset folder,
# on the bundled dataset, whose results bench_plans then reads
BENCH = $(filter-out benchmarks/bench_dataset.py,$(sort $(wildcard benchmarks/bench_*.py)))

bench: system-deps $(STAMP)
	for b in $(filter-out benchmarks/bench_plans.py,$(BENCH)); do $(PY) $$b || exit 1; done
	$(PY) benchmarks/bench_dataset.py data/objects --results /tmp/regrasp-bench-results
	$(PY) benchmarks/bench_plans.py --results /tmp/regrasp-bench-results

# every benchmark at its --quick size (tests/test_benchmarks.py runs the same); bench_dataset
# on one bundled object (the L-prism) copied to a temporary folder of its own
bench-quick: system-deps $(STAMP)
	for b in $(BENCH); do $(PY) $$b --quick || exit 1; done
	d=$$(mktemp -d) && cp data/objects/lprism.glb $$d/ && \
	  $(PY) benchmarks/bench_dataset.py $$d --quick --results $$d/results; \
	  rc=$$?; rm -rf $$d; exit $$rc

clean:
	rm -rf results .snakemake report.html
