# Two entry points for a fresh machine (Python 3.11+ and pip):
#   make demo   set up .venv from the lock and run the main job
#   make test   set up .venv from the lock and run the test suite (what .ci/run calls)
# More:
#   make rl           add the optional learning stack from its lock (Stable-Baselines3 + PyTorch, ~5.5 GB; make test does not need it)
#   make test-latest  a separate .venv-latest from pyproject's version ranges alone (today's newest releases), then the suite
#   make lock         refresh requirements/lock*.txt after a change of pyproject's dependencies (locked versions kept)
#   make lock-upgrade move every locked package to its newest allowed release (then regenerate the committed reports: docs/environment.md)
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements/lock.txt
LOCK_RL := requirements/lock-rl.txt
LATEST := .venv-latest
# uv resolves the locks (universal: every platform and Python >= 3.11); pip installs them, so users need only pip
UV_VERSION := 0.13.15
UV := .tools/bin/uv
COMPILE := UV_PYTHON_DOWNLOADS=never $(UV) pip compile pyproject.toml --universal --generate-hashes --python-version 3.11 \
	--custom-compile-command "make lock" --quiet

.PHONY: setup demo test test-latest lint model rl lock lock-upgrade clean

# Exactly the locked versions: hashes checked, no dependency resolution (--no-deps), then the package itself
$(STAMP): pyproject.toml $(LOCK)
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps -e .
	$(BIN)/python -c "from mjdetumble.analytic import rollout_numba; rollout_numba.warm_up()"  # numba compiles the tracker's, env's and planner's kernels once
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python scripts/track.py --case 1 --render --out out/case1

test: $(STAMP)
	MUJOCO_GL=egl MJDETUMBLE_ENVIRONMENT=locked $(BIN)/python -m pytest -q

# The newest releases pyproject allows, in an environment of their own; the reproduction check then compares
# at the physical tolerances of mjdetumble/reproduce/tolerances.toml (docs/environment.md)
test-latest:
	rm -rf $(LATEST)
	$(PY) -m venv $(LATEST)
	$(LATEST)/bin/pip install --quiet --upgrade pip
	$(LATEST)/bin/pip install --quiet -e '.[test,cluster]'
	$(LATEST)/bin/python -c "import importlib.metadata as m; print('test-latest:', ', '.join(p + ' ' + m.version(p) for p in ('mujoco', 'numpy', 'scipy', 'gymnasium', 'numba')))"
	MUJOCO_GL=egl MJDETUMBLE_ENVIRONMENT=latest $(LATEST)/bin/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check mjdetumble envs scripts tests

rl: $(STAMP)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(LOCK_RL)
	$(BIN)/pip install --quiet --no-deps -e .

model: $(STAMP)
	$(BIN)/python scripts/make_model.py

$(UV):
	$(PY) -m venv .tools
	.tools/bin/pip install --quiet uv==$(UV_VERSION)

# Keeps every locked version that still satisfies pyproject (uv reads the existing file as its preferences)
lock: $(UV)
	$(COMPILE) --extra test --extra cluster -o $(LOCK)
	$(COMPILE) --extra test --extra cluster --extra rl -c $(LOCK) -o $(LOCK_RL)

lock-upgrade: $(UV)
	$(COMPILE) --upgrade --extra test --extra cluster -o $(LOCK)
	$(COMPILE) --upgrade --extra test --extra cluster --extra rl -c $(LOCK) -o $(LOCK_RL)

clean:
	rm -rf $(VENV) $(LATEST) .tools out .pytest_cache
