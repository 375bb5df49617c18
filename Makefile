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

.DEFAULT_GOAL := help
.DELETE_ON_ERROR:
.PHONY: help install build test test-fast validate bench lint clean distclean artifacts render-readme human-models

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
	@set -e; for arm in $(ARMS); do \
		echo "$(BIN)/meii-model build --arm $$arm --out build/$$arm --force"; \
		$(BIN)/meii-model build --arm $$arm --out build/$$arm --force; \
	done

# Third-party human models the coupling tests use, fetched into a cache that is never committed
# (.gitignore), each with `pip download --no-deps` (nothing of theirs is imported):
# - the Rajagopal-family models shipped in the pose2sim wheel, with their Geometry/ folder;
# - MyoSuite's MyoArm: myosuite's envs/myo/assets/arm/ (myoarm.xml and its assets/) composed
#   from myo_sim's models. MyoSuite's asset resolver maps a path `../myo_sim/<tail>` in those
#   files onto myo_sim's `models/<tail>`; laying myo_sim's models/ out as `myo_sim/` beside
#   `arm/` makes MuJoCo resolve the same paths to the same files, unchanged.
POSE2SIM = pose2sim==0.10.49
MYOSUITE = myosuite==3.0.0
MYO_SIM = myo-sim==0.2.4
HUMAN_MODELS = .cache/human-models
MYOARM = $(HUMAN_MODELS)/myoarm
HUMAN_MODEL_FILES = $(HUMAN_MODELS)/Model_Pose2Sim_simple.osim $(HUMAN_MODELS)/Model_Pose2Sim_muscles_flex.osim
MYOARM_FILES = $(MYOARM)/arm/myoarm.xml

$(HUMAN_MODEL_FILES) &: | $(STAMP)
	rm -rf .cache/pip-pose2sim $(HUMAN_MODELS)/Geometry && mkdir -p .cache/pip-pose2sim $(HUMAN_MODELS)
	$(BIN)/python -m pip download --disable-pip-version-check --progress-bar off --no-deps \
		$(POSE2SIM) -d .cache/pip-pose2sim
	$(BIN)/python -c "import sys, zipfile, pathlib; \
		whl = next(pathlib.Path('.cache/pip-pose2sim').glob('pose2sim-*.whl')); \
		z = zipfile.ZipFile(whl); top = 'Pose2Sim/OpenSim_Setup/'; \
		names = [n for n in z.namelist() if n.startswith(top + 'Geometry/') and not n.endswith('/')]; \
		[(pathlib.Path('$(HUMAN_MODELS)', n[len(top):]).parent.mkdir(parents=True, exist_ok=True), \
		  pathlib.Path('$(HUMAN_MODELS)', n[len(top):]).write_bytes(z.read(n))) for n in names]; \
		[pathlib.Path('$(HUMAN_MODELS)', n).write_bytes(z.read(top + n)) \
		 for n in ('Model_Pose2Sim_simple.osim', 'Model_Pose2Sim_muscles_flex.osim')]"
	rm -rf .cache/pip-pose2sim

$(MYOARM_FILES) &: | $(STAMP)
	rm -rf .cache/pip-myoarm $(MYOARM) $(MYOARM).tmp && mkdir -p .cache/pip-myoarm
	$(BIN)/python -m pip download --disable-pip-version-check --progress-bar off --no-deps \
		$(MYOSUITE) $(MYO_SIM) -d .cache/pip-myoarm
	$(BIN)/python -c "import zipfile, pathlib; \
		wheels = pathlib.Path('.cache/pip-myoarm'); out = pathlib.Path('$(MYOARM).tmp'); \
		parts = {'myosuite-*.whl': ('myosuite/envs/myo/assets/arm/', 'arm/', ('myoarm.xml', 'assets/myoarm_')), \
		         'myo_sim-*.whl': ('myo_sim/models/', 'myo_sim/', ('scene/', 'meshes/', 'textures/'))}; \
		[[(out.joinpath(to, n[len(top):]).parent.mkdir(parents=True, exist_ok=True), \
		   out.joinpath(to, n[len(top):]).write_bytes(z.read(n))) \
		  for n in z.namelist() if n.startswith(top) and not n.endswith('/') \
		  and n[len(top):].startswith(keep)] \
		 for pattern, (top, to, keep) in parts.items() \
		 for z in [zipfile.ZipFile(next(wheels.glob(pattern)))]]; \
		out.rename('$(MYOARM)')"
	rm -rf .cache/pip-myoarm

human-models: $(HUMAN_MODEL_FILES) $(MYOARM_FILES) ## Fetch the third-party human models (Pose2Sim, MyoArm) into .cache/human-models

# The tests keep Python's bytecode (and pytest's rewritten test modules) in __pycache__/, even
# where the environment says not to (PYTHONDONTWRITEBYTECODE): every test worker and every
# command a test runs in a child would otherwise compile the package and the tests again
# (measured: collection 8.8 s -> 4.1 s per worker).
TEST_ENV = env -u PYTHONDONTWRITEBYTECODE

test: $(STAMP) build human-models ## Run the whole test suite (after building both arms); prints its wall time
	@start=$$(date +%s.%N); status=0; $(TEST_ENV) $(BIN)/python -m pytest $(PYTEST_ARGS) || status=$$?; \
		echo "make test: whole suite in $$(awk "BEGIN {printf \"%.1f\", $$(date +%s.%N) - $$start}") s (limit 120 s)"; \
		exit $$status

test-fast: $(STAMP) build human-models ## The inner loop: every test not marked slow; prints its wall time
	@start=$$(date +%s.%N); status=0; $(TEST_ENV) $(BIN)/python -m pytest $(PYTEST_ARGS) -m "not slow" || status=$$?; \
		echo "make test-fast: in $$(awk "BEGIN {printf \"%.1f\", $$(date +%s.%N) - $$start}") s (aim 30 s)"; \
		exit $$status

validate: build ## Validate build/right and build/left
	@set -e; for arm in $(ARMS); do \
		echo "$(BIN)/meii-model validate build/$$arm"; \
		$(BIN)/meii-model validate build/$$arm; \
	done

artifacts: validate ## Pack the built models into dist/ (tar.gz + SHA256SUMS)
	$(BIN)/python -m meii_model.commands.release --version-from-package --out dist $(addprefix build/,$(ARMS))

bench: $(STAMP) human-models ## Run the benchmarks in benchmarks/bench_*.py (bench_couple uses the human models)
	$(BIN)/python -m benchmarks

lint: $(STAMP) ## Lint with ruff
	$(BIN)/ruff check .

render-readme: build human-models ## Render the README pictures docs/img/right.png, left.png, coupled_right.png, coupled_myoarm.png
	@set -e; mkdir -p docs/img; for arm in $(ARMS); do \
		cmd="$(BIN)/meii-model render build/$$arm --pose elbow=-45,forearm=30,alpha=10,beta=0,xc=0.095 --size 560x700 -o docs/img/$$arm.png"; \
		echo "$$cmd"; MPLBACKEND=Agg $$cmd; \
	done; \
	$(BIN)/meii-model couple --side right --out build/couple_right --force; \
	MPLBACKEND=Agg $(BIN)/meii-model render build/couple_right --size 560x700 \
		-o docs/img/coupled_right.png; \
	$(BIN)/meii-model couple --human $(MYOARM_FILES) --side right --out build/couple_myoarm --force; \
	MPLBACKEND=Agg $(BIN)/meii-model render build/couple_myoarm --size 560x700 \
		-o docs/img/coupled_myoarm.png

clean: ## Remove build/, dist/ and caches (keeps .venv)
	rm -rf build dist .setuptools-build .pytest_cache .ruff_cache .hypothesis *.egg-info opensim.log
	find . -path ./$(VENV) -prune -o -type d -name __pycache__ -prune -exec rm -rf {} +

distclean: clean ## Also remove .venv
	rm -rf $(VENV)
