# handlfd — two commands on a fresh machine with Python 3.11:
#   make demo   install and run the whole pipeline on the bundled demonstration
#   make test   install with the test extras and run the test suite
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
DEMO_OUT ?= handlfd-demo

.PHONY: demo test lint bench bundle templates clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[sim,ui]'
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[sim,capture,ui,dataset,cluster,test]'
	touch $@ $(VENV)/.installed

demo: $(VENV)/.installed
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/handlfd demo --out $(DEMO_OUT) --force

test: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks scripts
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks scripts

bench: $(VENV)/.installed-test
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

# Regenerate the recording shipped in the package (a golden file: run it when
# the synthesizer changes on purpose; tests/test_bundled.py checks it matches).
bundle: $(VENV)/.installed
	$(BIN)/python -m handlfd synth scenario1 --seed 2026 --noise realistic --hand-rate 15 \
		--out src/handlfd/data/demo --force

# Regenerate the default skill templates shipped in the package (9 labelled
# synthesized recordings per skill, seed 0; benchmarks use other seeds). The rule for
# segments no skill explains is calibrated on these recordings, on the same with harsh
# noise and on both at 4 Hz (a noisy or sparse recording's skills must not read as
# unknown); scripts/calibrate_unknown.py stores it, the HMMs unchanged.
TEMPLATE_RECORDINGS := build/template-recordings
templates: $(VENV)/.installed
	$(BIN)/handlfd synth templates --out $(TEMPLATE_RECORDINGS)/realistic --seed 0 --force
	$(BIN)/handlfd synth templates --out $(TEMPLATE_RECORDINGS)/harsh --seed 0 \
		--noise harsh --force
	$(BIN)/handlfd synth templates --out $(TEMPLATE_RECORDINGS)/realistic4 --seed 0 \
		--hand-rate 4 --force
	$(BIN)/handlfd synth templates --out $(TEMPLATE_RECORDINGS)/harsh4 --seed 0 \
		--noise harsh --hand-rate 4 --force
	$(BIN)/handlfd templates train $(TEMPLATE_RECORDINGS)/realistic \
		--out src/handlfd/segmentation/default_templates.json --force
	$(BIN)/python scripts/calibrate_unknown.py $(TEMPLATE_RECORDINGS) \
		src/handlfd/segmentation/default_templates.json

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache .ruff_cache
