# Everyday commands, run in the virtual environment the README's set-up makes:
#   python3 -m venv .venv && .venv/bin/pip install -e ".[test]"
# `make help` lists the targets; VENV=path/to/venv points them at another environment.

VENV ?= .venv
BIN := $(VENV)/bin
PYTHON := $(BIN)/python
# extra arguments for the commands that take them: make benchmark ARGS="--suite quick"
ARGS ?=
# notebooks to rebuild by number prefix (all five when empty): make notebooks NB=04
NB ?=

.DEFAULT_GOAL := help
.PHONY: help lint format typecheck test test-fast docs notebooks speed benchmark

help: ## list the targets
	@awk 'BEGIN {FS = ":.*## "} /^[a-z-]+:.*## / {printf "  %-10s %s\n", $$1, $$2}' $(MAKEFILE_LIST)

lint: ## ruff: lint and check the formatting (changes nothing)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: ## ruff: fix what the linter can, then format
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

typecheck: ## mypy on cfr_gym, baselines and agents in their installed layout (tools/typecheck.py)
	$(PYTHON) tools/typecheck.py

test: ## the README's test command (pyproject's addopts leave out the tests marked slow)
	$(PYTHON) -m pytest $(ARGS)

test-fast: ## the tests not marked slow, whatever addopts say
	$(PYTHON) -m pytest -m "not slow" $(ARGS)

docs: ## regenerate docs/environments.md, then build the site with mkdocs (if installed) into site/
	$(PYTHON) -m cfr_gym.envs.docs > docs/environments.md.new || { rm -f docs/environments.md.new; exit 1; }
	mv docs/environments.md.new docs/environments.md
	@if [ -x $(BIN)/mkdocs ]; then \
		echo "$(BIN)/mkdocs build --strict"; $(BIN)/mkdocs build --strict; \
	else \
		echo "mkdocs is not installed in $(VENV) (pip install -e \".[docs]\"): site not built"; \
	fi

notebooks: ## rewrite notebooks/*.ipynb from tools/build_notebooks.py and execute them, keeping the outputs
	$(PYTHON) tools/build_notebooks.py $(NB)

speed: ## cfr-gym speed: env-steps per second on this machine
	$(BIN)/cfr-gym speed $(ARGS)

benchmark: ## cfr-gym benchmark: the thesis suite; table on stdout, results in benchmark_out/
	$(BIN)/cfr-gym benchmark $(ARGS)
