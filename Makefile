# robodance: one command to set up, test, see a robot dance, and measure.
#   make setup   .venv with everything (and the apt packages the tests need, when missing), the studio's page
#   make web     build the studio's page (web/, npm ci + vite) into robodance/studio/static
#   make demo    generate -> retarget -> check -> play in MuJoCo -> out/demo.mp4
#   make test    ruff, mypy, pytest, firmware host tests, fuzz smoke, simavr end to end
#   make bench   every benchmark in bench/, then docs/BENCHMARKS.md
#   make model   retrain the shipped default model on the procedural corpus
#   make lifter  retrain the shipped 2-D -> 3-D lifter on the procedural corpus (about 10 min, 1 thread)
#   make fuzz    the long firmware fuzz run
#   make lock    bring requirements.lock in line with pyproject.toml (new packages; other pins kept)
#   make upgrade re-resolve every pin of requirements.lock to the newest the bounds allow, on purpose
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
BIN    := $(VENV)/bin
# Exact versions of every package of every extra and of the dev tools; `make lock` refreshes it.
LOCK   := requirements.lock
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: setup system-deps venv web web-test lock upgrade _lock-fixup test lint type pytest firmware firmware-test demo bench model lifter fuzz clean

setup: system-deps venv web

system-deps:
	@tools/install-system-deps.sh

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r $(LOCK)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $@

# The studio's front end (TypeScript + Vite + three.js, locked by web/package-lock.json): built into the Python
# package, where the server and the wheel find it; users of the wheel need no Node.js.
WEB_SRC := $(wildcard web/src/*) web/index.html web/vite.config.ts web/tsconfig.json
web: robodance/studio/static/index.html

web/node_modules/.package-lock.json: web/package.json web/package-lock.json
	@node -e 'process.exit(Number(process.versions.node.split(".")[0]) < 20 ? 1 : 0)' 2>/dev/null || \
	  { echo "robodance: error: building the studio's page needs Node.js >= 20 with npm" >&2; exit 2; }
	cd web && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

robodance/studio/static/index.html: web/node_modules/.package-lock.json $(WEB_SRC)
	cd web && npm run --silent build

web-test: web/node_modules/.package-lock.json
	cd web && npx tsc --noEmit && npx vitest run

# pip-compile (not uv): only pip sees the CPU torch build on this machine's disk. The local "+cpu" label is
# dropped so that `torch==2.13.0` also resolves where that file is not on disk, and the project's own line
# (pulled in by the `all` extra) is dropped: `make setup` installs it editable.
#   make lock      add what pyproject.toml now asks for, keeping every other pin as it is
#   make upgrade   re-resolve every pin to the newest release the bounds allow (then `make test`)
PIP_COMPILE = $(BIN)/pip-compile --quiet --all-extras --strip-extras --allow-unsafe --no-emit-index-url \
	--no-emit-find-links -o $(LOCK) pyproject.toml

lock: venv
	$(PIP_COMPILE)
	@$(MAKE) --no-print-directory _lock-fixup

upgrade: venv
	$(PIP_COMPILE) --upgrade
	@$(MAKE) --no-print-directory _lock-fixup

_lock-fixup:
	sed -i -E -e 's/^(torch==[^+ ]+)\+cpu/\1/' -e '/^robodance @ /,+1d' $(LOCK)
	$(PY) -m pip install --quiet -r $(LOCK)
	@touch $(VENV)/.installed

test: lint type web-test pytest firmware-test

lint: venv
	$(BIN)/ruff check robodance tests bench tools
	$(BIN)/ruff format --check robodance tests bench tools

type: venv
	$(BIN)/mypy

pytest: venv web
	$(BIN)/pytest -q -n 2 --dist loadgroup

firmware:
	$(MAKE) -C firmware

firmware-test:
	$(MAKE) -C firmware test PYTEST_E2E=0  # the simavr end-to-end tests run in `pytest` (tests/firmware)

demo: venv
	@mkdir -p out
	$(BIN)/robodance demo -o out

bench: venv
	$(PY) bench/run_all.py

model: venv
	$(PY) -m robodance.generate.build_model

lifter: venv
	OMP_NUM_THREADS=1 nice -n 10 $(PY) -m robodance.retarget.lifter_train

fuzz:
	$(MAKE) -C firmware fuzz

clean:
	rm -rf out build dist .pytest_cache .mypy_cache .ruff_cache robodance/studio/static
	$(MAKE) -C firmware clean
