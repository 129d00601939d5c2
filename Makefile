# The two set-up commands of the README: `make run` and `make test`.
# Each installs what it needs first (venv, npm packages, the frontend build,
# Debian's chromium for the browser tests, PostgreSQL for the database tests),
# then runs.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
FRONTEND_SRC := $(shell find frontend/src frontend/index.html frontend/vite.config.ts frontend/tsconfig*.json -type f 2>/dev/null)

.PHONY: run test test-slow bench venv frontend chromium postgres pdftools nginx clean

run: venv frontend
	$(VENV)/bin/rehab run

test: venv frontend chromium postgres pdftools nginx
	cd frontend && npm test
	$(PY) -m pytest -m "not slow" --durations=40

# Opt-in: soak and long tests (marker `slow`).
test-slow: venv frontend chromium postgres nginx
	$(PY) -m pytest -m slow

bench: venv
	$(PY) -m bench.session_loop

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $@

frontend: frontend/dist/index.html

frontend/node_modules/.installed: frontend/package.json frontend/package-lock.json
	cd frontend && npm ci --no-audit --no-fund
	touch $@

frontend/dist/index.html: frontend/node_modules/.installed $(FRONTEND_SRC)
	cd frontend && npm run build

chromium:
	@command -v chromium >/dev/null || { $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; }

# The report tests render the session PDF to an image (pdftoppm) and read its text (pdftotext).
pdftools:
	@command -v pdftoppm >/dev/null || { $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq poppler-utils; }

# The PostgreSQL tests start their own throw-away server from Debian's binaries.
postgres:
	@ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || { $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql; }

# The reverse-proxy tests run Debian's nginx with a config of their own in a temporary
# folder (deploy/nginx/); the package's own service is not used.
nginx:
	@test -x /usr/sbin/nginx || { $(SUDO) apt-get update -qq && $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nginx; }

clean:
	rm -rf $(VENV) frontend/node_modules frontend/dist
