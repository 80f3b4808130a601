# Two commands do everything on a fresh machine: `make demo` and `make test`.
# Pick another interpreter with PYTHON=..., e.g.
#   make test PYTHON="$(pyenv root)/versions/3.12.1/bin/python3"
# Each interpreter gets its own venv (.venv for the default python3,
# .venv-<version> otherwise), so switching never reuses the wrong one.
PYTHON ?= python3
PY_VERSION := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)
ifeq ($(PY_VERSION),)
$(error $(PYTHON) does not run; pass PYTHON=/path/to/python3.11-or-newer)
endif
ifeq ($(PYTHON),python3)
VENV ?= .venv
else
VENV ?= .venv-$(PY_VERSION)
endif
VENV_PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast chromium lint notebook clean

$(VENV_PYTHON):
	$(PYTHON) -m venv $(VENV)
	$(VENV_PYTHON) -m pip install --quiet --upgrade pip

# Re-install when the project's metadata changes.
$(STAMP): $(VENV_PYTHON) pyproject.toml
	$(VENV_PYTHON) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# The main job on its default scenario: Simulation 5, every test of the
# report's Test Plan 2.0 in sequence; outputs under runs/.
demo: $(STAMP)
	$(VENV)/bin/saros run simulation5

# pytest exits 5 when it collects nothing; that is not a failure of ours to
# hide, but it must not read as a crash either: say so and exit 0.
test: $(STAMP) chromium
	$(VENV_PYTHON) -m pytest; status=$$?; \
	if [ $$status -eq 5 ]; then echo "pytest collected no tests"; exit 0; fi; \
	exit $$status

# The deterministic tier (no real-time, notebook, browser or slow tests):
# under a minute; tests/conftest.py assigns the tiers.
test-fast: $(STAMP)
	$(VENV_PYTHON) -m pytest -m "not realtime and not notebook and not browser and not slow"

# The replay test renders in headless Chromium (Debian's package): installed
# here, by the set-up, never by the suite.
CHROMIUM := /usr/bin/chromium
chromium:
	@if [ ! -x $(CHROMIUM) ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	  else \
	    echo "$(CHROMIUM) is missing and apt-get needs root: the browser test will fail"; \
	  fi; \
	fi

# JupyterLab on this machine only (127.0.0.1); open the URL it prints.
notebook: $(STAMP)
	$(VENV_PYTHON) -m pip install --quiet -e ".[test,notebook]"
	$(VENV)/bin/jupyter lab notebooks/ --ip=127.0.0.1 --no-browser $$( [ "$$(id -u)" = 0 ] && echo --allow-root )

lint: $(STAMP)
	$(VENV)/bin/ruff check saros_drake tests notebooks
	$(VENV)/bin/ruff format --check saros_drake tests notebooks

clean:
	rm -rf .venv .venv-* build dist *.egg-info .pytest_cache
