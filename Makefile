# The whole set-up is `make demo` or `make test`: both create .venv and install synth.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench docs fuzz tools clean regenerate

# constraints.txt pins every library to the version the committed output was made with.
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test,fmu,docs]'
	touch $(STAMP)

# Cross compiler and newlib for the Cortex-M4F checks, QEMU for processor-in-the-loop runs,
# cppcheck for the MISRA check, Frama-C (Eva) for the proofs and valgrind for the benchmarks,
# from Debian's packages; skipped (with a note) where apt-get is not usable.
TOOLS = arm-none-eabi-gcc qemu-system-arm valgrind cppcheck frama-c
tools:
	@missing=""; for t in $(TOOLS); do command -v $$t >/dev/null 2>&1 || missing="$$missing $$t"; done; \
	if [ "$$(arm-none-eabi-gcc -print-file-name=libc.a 2>/dev/null)" = libc.a ]; then missing="$$missing newlib"; fi; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	      gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm valgrind cppcheck frama-c-base >/dev/null) \
	      || echo "note: could not install$$missing; those checks will be skipped"; \
	  else echo "note:$$missing missing and apt-get not usable; those checks will be skipped"; fi; \
	fi

# The design step runs here into build/ (the build ships the design committed beside the model,
# examples/hydraulic_cylinder.design.yaml: `synth design examples/hydraulic_cylinder.yaml` rewrites it).
demo: $(STAMP)
	@mkdir -p build/demo
	$(VENV)/bin/synth design examples/hydraulic_cylinder.yaml -o build/demo/hydraulic_cylinder.design.yaml
	$(VENV)/bin/synth analyze examples/hydraulic_cylinder.yaml
	$(VENV)/bin/synth examples/hydraulic_cylinder.yaml
	$(VENV)/bin/synth simulate examples/hydraulic_cylinder.yaml --scenario all

# The suite runs in parallel (pytest-xdist, work stealing: a long test no longer idles a worker at the end),
# one worker per core up to four: 2 cores took 9.5
# minutes on the machine it was last measured on (2026-12-24; CI's are slower by about a tenth).
TEST_WORKERS ?= $(shell n=$$(nproc 2>/dev/null || echo 2); [ $$n -gt 4 ] && n=4; echo $$n)
test: $(STAMP) tools
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist worksteal

# The benchmark figures, each section written to docs/bench/<section>.txt as it completes (the
# Measurements page and the guides' figures read them); SECTIONS="identify pil" runs those alone.
bench: $(STAMP) tools
	$(PY) bench/run.py $(SECTIONS)

# The documentation site (docs/, Sphinx with MyST) as HTML in build/docs, offline; a warning is an
# error. The suite builds it too (tests/test_docs.py), and runs its examples.
docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -q -b html docs build/docs
	@echo "build/docs/index.html"

# Mutation fuzzer over the model files (tests/fuzzing.py): FUZZ_MINUTES of cases, then the table
# of outcomes; cases that broke a promise are saved in fuzz/out/.
FUZZ_MINUTES ?= 30
FUZZ_SEED ?= 1
fuzz: $(STAMP)
	$(PY) fuzz/run.py --minutes $(FUZZ_MINUTES) --seed $(FUZZ_SEED)

# Rebuild the committed reference output and the golden C after a change to the generators (it
# ships the recorded design; run `synth design examples/hydraulic_cylinder.yaml` first to redesign).
regenerate: $(STAMP)
	$(VENV)/bin/synth examples/hydraulic_cylinder.yaml
	$(VENV)/bin/synth tests/models/mimo_valves.yaml -o build/golden
	cp build/golden/mimo_valves.c build/golden/mimo_valves.h tests/golden/mimo_valves/

clean:
	rm -rf $(VENV) build *.egg-info bench/out
