# packmotion: thin wrappers. Every target creates .venv and installs the project when missing.
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
export PATH := $(CURDIR)/$(BIN):$(PATH)

.PHONY: demo test test-long lint verilog synth bench waves regmap clean distclean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/packmotion demo --out build/demo

# -n auto: one pytest-xdist worker per core (every co-simulation builds in its own folder)
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist worksteal

test-long: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist worksteal --run-slow

lint: $(STAMP)
	$(BIN)/ruff check .

verilog: $(STAMP)
	$(BIN)/python -m hdl.build --out build/motion_core.v

synth: $(STAMP)
	$(BIN)/python -m hdl.build --out build/motion_core.v
	$(BIN)/python -m sim.synth --verilog build/motion_core.v --top motion_core --out build/synth

bench: $(STAMP)
	$(BIN)/python -m bench

# WAVES=1 works for any cocotb test (FST under build/cocotb/<test>/<sim>/); this target records
# the short end-to-end core test, whose FST a viewer opens in a second.
waves: $(STAMP)
	WAVES=1 $(BIN)/python -m pytest -q cocotb_tests/test_core.py
	@ls build/cocotb/core_*/*/*.fst

regmap: $(STAMP)
	$(BIN)/python -m sim.gen_regmap

clean:
	rm -rf build .pytest_cache .hypothesis
	find . -name __pycache__ -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV) *.egg-info
