# finbench top level: `make demo` sets up and runs the main job on the simulated bench; `make test` sets up and runs every test.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup system-deps venv firmware demo test lint generate bench reliability reliability-ci clean
setup: system-deps venv firmware

system-deps:
	@scripts/install-system-deps

venv: $(VENV)/.installed
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q -c constraints.txt -e '.[dev]'
	touch $@

firmware:
	$(MAKE) -C firmware host

demo: setup
	$(BIN)/finbench demo

lint: venv
	$(BIN)/ruff check .

test: setup lint
	$(BIN)/python -m pytest
	$(MAKE) reliability-ci

reliability: setup
	FINBENCH_RELIABILITY=full $(BIN)/python -m pytest tests/reliability

reliability-ci: setup
	FINBENCH_RELIABILITY=ci $(BIN)/python -m pytest tests/reliability

generate: venv
	$(BIN)/python -m protocol.codegen
	$(BIN)/python -m domain.codegen
	$(BIN)/python firmware/sim/codegen.py

bench: setup
	@for b in tests/benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	$(MAKE) -C firmware clean
	rm -rf $(VENV) .pytest_cache .ruff_cache
