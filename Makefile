# UniDex: the two commands of the README, and their set-up.
#
#   make demo   set up .venv (first run only) and run the demo
#   make test   set up .venv (first run only) and run the whole test suite
#
# The set-up creates .venv with $(PYTHON) (>= 3.10), installs torch FIRST and pinned (otherwise pip
# pulls a multi-GB CUDA build), then unidex-core with all extras and every first-party plugin
# distribution under plugins/ (the template plugins/unidex-hands-example is not installed).
# A stamp file makes later runs fast; it is redone when a pyproject.toml changes or a plugin appears.

PYTHON ?= python3
VENV ?= .venv
TORCH ?= torch==2.13.0
# extra pip arguments for the torch step only (e.g. --index-url of a CPU-only mirror)
TORCH_PIP_ARGS ?=
PYTEST_ARGS ?=

PY := $(VENV)/bin/python
STAMP := $(VENV)/.unidex-installed
TEMPLATE := plugins/unidex-hands-example
PLUGINS := $(filter-out $(TEMPLATE),$(patsubst %/pyproject.toml,%,$(wildcard plugins/unidex-*/pyproject.toml)))
MANIFESTS := pyproject.toml $(foreach p,$(PLUGINS),$(p)/pyproject.toml)

.PHONY: demo test install browser docs docs-check clean-venv

demo: $(STAMP)
	$(VENV)/bin/unidex demo

test: $(STAMP) browser
	@$(PY) -m pytest -q $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5); that is a failure" >&2; fi; \
	exit $$rc

install: $(STAMP)

# Debian's chromium for the calibration GUI's browser test (installed when missing and apt-get can run;
# without it that one test skips and says why)
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian's chromium for the browser test"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	      || echo "warning: could not install chromium; the browser test will skip" >&2; \
	  else echo "note: chromium not found; the browser test will skip (apt-get install chromium)" >&2; fi; }

# regenerate / check docs/cli.md from the CLI's --help
docs: $(STAMP)
	$(PY) -m unidex_core.cli.gendoc --output docs/cli.md

docs-check: $(STAMP)
	$(PY) -m unidex_core.cli.gendoc --output docs/cli.md --check

$(PY):
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 10) else "UniDex needs Python >= 3.10; set PYTHON=python3.X")'
	$(PYTHON) -m venv $(VENV)

# the list of plugin folders is part of the stamp, so a new plugin triggers a re-install
$(STAMP): $(PY) $(MANIFESTS) Makefile
	$(PY) -m pip install --quiet $(TORCH_PIP_ARGS) "$(TORCH)"
	$(PY) -m pip install --quiet "$(TORCH)" -e ".[all,dev]" $(foreach p,$(PLUGINS),-e "$(p)")
	@echo "$(PLUGINS)" > $@

# a plugin folder added or removed since the last install
ifneq ($(wildcard $(STAMP)),)
ifneq ($(strip $(shell cat $(STAMP))),$(strip $(PLUGINS)))
$(STAMP): FORCE
endif
endif

.PHONY: FORCE
FORCE:

clean-venv:
	rm -rf $(VENV)
