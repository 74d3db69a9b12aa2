# Every target sets itself up: on a fresh clone `make run` and `make test` work alone.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup derive controller run test bench pil clean

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	PIP_CONSTRAINT=$(CURDIR)/constraints.txt $(PY) -m pip install --quiet -e '.[test,plot]'
	touch $(STAMP)

derive: $(STAMP)
	$(PY) -m derive generated

controller: $(STAMP)
	$(PY) -m qubegen codegen --out generated --build

OUT ?= out

run: $(STAMP)
	$(PY) -m qubegen all --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_pipeline.py
	$(PY) benchmarks/bench_simulate.py
	$(PY) benchmarks/bench_controller.py
	$(PY) benchmarks/bench_robust.py
	$(PY) benchmarks/bench_swingup.py
	$(PY) benchmarks/bench_tune.py
	$(PY) benchmarks/bench_identify.py
	$(PY) benchmarks/bench_pil.py

# The controller on emulated microcontrollers (QEMU Cortex-M4F, simavr ATmega328P):
# size, stack, worst-case step and the bit-exact comparison with the host build.
# As root it installs the cross tools with apt-get; otherwise it prints the command.
pil: $(STAMP)
	$(PY) -m qubegen.pil --install

clean:
	rm -rf build out .pytest_cache
