# The two commands a newcomer needs: `make run` and `make test`.
# Both create the virtual environment at .venv from the lock files first.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
# pytest-xdist worker processes for the tests not marked `alone` (make test and test-fast):
# one more than the cores, as many tests wait on the wall clock (a loop process, a live
# server). Then those marked `alone` one at a time: beside other tests, the serial glove's
# emulator missed its deadlines, and two browsers at once once made a mirror session trip
# `oscillation` (docs/performance.md). PYTEST_WORKERS=0: one process. `--dist loadgroup`:
# the tests of one `xdist_group` share a worker, and so their module's costly fixtures.
PYTEST_WORKERS ?= $(shell echo $$(( $$(nproc) + 1 )))

.PHONY: run test test-fast lint format lock bench reproduce clean frontend frontend-check frontend-dev chromium screenshots

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.installed-dev: $(BIN)/python requirements-dev.lock pyproject.toml
	$(BIN)/pip install --quiet -r requirements-dev.lock
	$(BIN)/pip install --quiet --no-deps -e .
	touch $@

# The dashboard (frontend/, docs/frontend.md): npm packages from package-lock.json, the
# API's types generated from the server's OpenAPI schema, the production build in
# frontend/dist (served by the server at /). None of these outputs is committed.
FRONTEND := frontend
NPM ?= npm
FRONTEND_SOURCES := $(shell find $(FRONTEND)/src -type f 2>/dev/null) $(FRONTEND)/index.html \
	$(FRONTEND)/vite.config.ts $(FRONTEND)/tsconfig.json
API_SOURCES := $(shell find backend hardware pamcore -name '*.py' 2>/dev/null)

$(FRONTEND)/node_modules/.installed: $(FRONTEND)/package.json $(FRONTEND)/package-lock.json
	cd $(FRONTEND) && $(NPM) ci --no-audit --no-fund
	touch $@

$(FRONTEND)/openapi.json: $(VENV)/.installed-dev $(API_SOURCES) $(FRONTEND)/scripts/dump_openapi.py
	$(BIN)/python $(FRONTEND)/scripts/dump_openapi.py > $@.tmp
	mv $@.tmp $@

$(FRONTEND)/src/api/schema.d.ts: $(FRONTEND)/openapi.json $(FRONTEND)/node_modules/.installed
	cd $(FRONTEND) && $(NPM) run --silent gen:api

$(FRONTEND)/dist/index.html: $(FRONTEND)/src/api/schema.d.ts $(FRONTEND_SOURCES) $(FRONTEND)/package-lock.json
	cd $(FRONTEND) && $(NPM) run --silent build

frontend: $(FRONTEND)/dist/index.html

# TypeScript's type check (the generated API types included) and the component tests.
frontend-check: $(FRONTEND)/src/api/schema.d.ts
	cd $(FRONTEND) && $(NPM) run --silent typecheck
	cd $(FRONTEND) && $(NPM) run --silent test

# Vite's dev server on :5173 with hot reload, proxying /api to a `make run` server.
frontend-dev: $(FRONTEND)/src/api/schema.d.ts
	cd $(FRONTEND) && $(NPM) run dev

# The browser tests (tests/e2e) drive Debian's Chromium; installed here when missing.
chromium:
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium)

# The server on the simulated glove and an SQLite file in ./data; prints its URL and,
# on the first start, the generated passwords of the admin and the demo therapist.
# The pictures of every page in docs/frontend.md and the README's, from the browser suite.
screenshots: $(VENV)/.installed-dev $(FRONTEND)/dist/index.html chromium
	PAMDASH_UPDATE_FIGURES=1 $(BIN)/pytest tests/e2e/test_screenshots.py tests/e2e/test_records.py -q

run: $(VENV)/.installed-dev $(FRONTEND)/dist/index.html
	$(BIN)/pamdash db upgrade
	$(BIN)/pamdash serve --demo

reproduce: $(VENV)/.installed-dev
	$(BIN)/pamdash bench reproduce --out results

test: $(VENV)/.installed-dev $(FRONTEND)/dist/index.html chromium
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(MAKE) --no-print-directory frontend-check
	$(BIN)/pytest -n $(PYTEST_WORKERS) --dist loadgroup -m "not alone"
	$(BIN)/pytest -m alone

# The edit loop: every test but the browser suite (e2e) and the slow ones, in a few minutes
# (README); `make test` runs them all, with the linters and the frontend's checks.
test-fast: $(VENV)/.installed-dev
	$(BIN)/pytest -n $(PYTEST_WORKERS) --dist loadgroup -m "not e2e and not slow and not alone"
	$(BIN)/pytest -m "alone and not e2e and not slow"

lint: $(VENV)/.installed-dev
	$(BIN)/ruff check .
	$(BIN)/mypy

format: $(VENV)/.installed-dev
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(VENV)/.installed-dev
	$(BIN)/python benchmarks/bench_closed_loop.py

# Regenerate the lock files after changing dependencies in pyproject.toml: the development
# one (make's venv) and the runtime one (the Docker image: no test or lint tools), pinned to
# the versions the tests ran with.
lock:
	$(BIN)/pip install --quiet uv
	$(BIN)/uv pip compile --quiet --python-version 3.11 --extra dev pyproject.toml -o requirements-dev.lock
	$(BIN)/uv pip compile --quiet --python-version 3.11 pyproject.toml -c requirements-dev.lock \
		-o requirements.lock

clean:
	rm -rf $(VENV) results .pytest_cache .mypy_cache .ruff_cache
	rm -rf $(FRONTEND)/dist $(FRONTEND)/node_modules $(FRONTEND)/openapi.json $(FRONTEND)/src/api/schema.d.ts test-artifacts
