# meii-model: build, test and package the MAHI Exo-II models.
# Everything runs from the virtualenv $(VENV), created on first use with `pip install -e '.[all]'`.
# The install is editable so that a change to the sources needs no reinstall (the library itself
# needs no file of the checkout: see the README for pip installs).

PYTHON ?= python3
VENV = .venv
BIN = $(VENV)/bin
STAMP = $(VENV)/.installed
ARMS = right left
PYTEST_ARGS ?= -q -n 2

# A subcommand "exists" once its module is in cli/commands/; until then the targets that need
# it say so and succeed. Once it exists, any failure of it fails the target.
has_cmd = test -f cli/commands/$(1).py

.DEFAULT_GOAL := help
.DELETE_ON_ERROR:
.PHONY: help install build test validate bench lint clean distclean artifacts render-readme

help: ## List the targets
	@echo "make targets:"
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | \
		awk 'BEGIN {FS = ":.*## "} {printf "  %-14s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' 2>/dev/null || { \
		echo "error: PYTHON=$(PYTHON) must be Python 3.11 or newer (found: $$($(PYTHON) --version 2>&1))" >&2; \
		exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --disable-pip-version-check --progress-bar off --upgrade pip 'setuptools>=77'
	$(BIN)/python -m pip install --disable-pip-version-check --progress-bar off -e '.[all]'
	touch $@

install: $(STAMP) ## Create .venv and install the project into it (editable, all extras)

build: $(STAMP) ## Build both arms into build/right and build/left
	@if $(call has_cmd,build); then \
		set -e; for arm in $(ARMS); do \
			echo "$(BIN)/meii-model build --arm $$arm --out build/$$arm --force"; \
			$(BIN)/meii-model build --arm $$arm --out build/$$arm --force; \
		done; \
	else echo "build command not available yet"; fi

test: $(STAMP) build ## Run the test suite (after building both arms)
	$(BIN)/python -m pytest $(PYTEST_ARGS)

validate: build ## Validate build/right and build/left
	@if $(call has_cmd,validate); then \
		set -e; for arm in $(ARMS); do \
			echo "$(BIN)/meii-model validate build/$$arm"; \
			$(BIN)/meii-model validate build/$$arm; \
		done; \
	else echo "validate command not available yet"; fi

artifacts: validate ## Pack the built models into dist/ (tar.gz + SHA256SUMS)
	@if $(call has_cmd,build); then \
		echo "$(BIN)/python -m meii_model.release --version-from-package --out dist build/right build/left"; \
		$(BIN)/python -m meii_model.release --version-from-package --out dist $(addprefix build/,$(ARMS)); \
	else echo "build command not available yet: no artifacts"; fi

bench: $(STAMP) ## Run the benchmarks in benchmarks/bench_*.py
	@if test -f benchmarks/__main__.py; then \
		$(BIN)/python -m benchmarks; \
	else echo "no benchmarks"; fi

lint: $(STAMP) ## Lint with ruff
	$(BIN)/ruff check .

render-readme: build ## Render the README pictures docs/img/right.png and docs/img/left.png
	@if $(call has_cmd,render); then \
		set -e; mkdir -p docs/img; for arm in $(ARMS); do \
			cmd="$(BIN)/meii-model render build/$$arm --pose elbow=-45,forearm=30,alpha=10,beta=0,xc=0.095 --size 560x700 -o docs/img/$$arm.png"; \
			echo "$$cmd"; MPLBACKEND=Agg $$cmd; \
		done; \
	else echo "render command not available yet"; fi

clean: ## Remove build/, dist/ and caches (keeps .venv)
	rm -rf build dist .setuptools-build .pytest_cache .ruff_cache .hypothesis *.egg-info opensim.log
	find . -path ./$(VENV) -prune -o -type d -name __pycache__ -prune -exec rm -rf {} +

distclean: clean ## Also remove .venv
	rm -rf $(VENV)
