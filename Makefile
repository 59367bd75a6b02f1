# slabtrack — the two set-up commands of the README:
#   make run    installs what it needs into .venv and runs the main job
#   make test   installs what it needs into .venv and runs the test suite
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= out

.PHONY: run test install clean bench

$(BIN)/activate:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.installed: $(BIN)/activate pyproject.toml
	$(BIN)/pip install --quiet -e ".[test]"
	touch $@

install: $(VENV)/.installed

run: install
	mkdir -p $(OUT)
	$(BIN)/slabtrack config --preset paper > $(OUT)/paper.toml
	$(BIN)/slabtrack run $(OUT)/paper.toml -o $(OUT)/paper.nc --plot $(OUT)/paper_deflection.png

test: install
	$(BIN)/python -m pytest -q

bench: install
	$(BIN)/python benchmarks/bench_single_run.py

clean:
	rm -rf $(VENV) $(OUT)
