# UniDex: the two commands of the README, and their set-up.
#
#   make demo   set up .venv (first run only) and run the demo
#   make test   set up .venv (first run only), run `make lint`, then the whole test suite
#   make lint   ruff check . and mypy (configured in pyproject.toml), from the repository root
#
# The set-up creates .venv with Python 3.12 (lerobot 0.6.x needs it; see FIND_PYTHON below), installs
# the `lerobot` extra of pyproject.toml FIRST (lerobot 0.6.1 and its torch: a CUDA build from PyPI that
# runs on CPU; about 6.4 GB in all), then unidex-core with all extras and every first-party plugin
# distribution under plugins/ (the template plugins/unidex-hands-example is not installed).
# A stamp file makes later runs fast; it is redone when a pyproject.toml changes or a plugin appears.

# the interpreter that creates .venv; empty = the first working Python $(PY_VERSION) among
# python$(PY_VERSION) on PATH, pyenv's versions/$(PY_VERSION)*, `uv python find $(PY_VERSION)`
PYTHON ?=
PY_VERSION ?= 3.12
VENV ?= .venv
# the extras installed first (torch comes from their ranges); the requirement itself is in pyproject.toml
FIRST_EXTRAS ?= lerobot
# extra pip arguments for that first step only (e.g. --index-url of a torch mirror)
TORCH_PIP_ARGS ?=
PYTEST_ARGS ?=

PY := $(VENV)/bin/python
STAMP := $(VENV)/.unidex-installed
TEMPLATE := plugins/unidex-hands-example
PLUGINS := $(filter-out $(TEMPLATE),$(patsubst %/pyproject.toml,%,$(wildcard plugins/unidex-*/pyproject.toml)))
MANIFESTS := pyproject.toml $(foreach p,$(PLUGINS),$(p)/pyproject.toml)

.PHONY: demo test lint install browser docs docs-check clean-venv

demo: $(STAMP)
	$(VENV)/bin/unidex demo

test: $(STAMP) browser lint
	@$(PY) -m pytest -q $(PYTEST_ARGS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests (exit 5); that is a failure" >&2; fi; \
	exit $$rc

# the lint and type checks `make test` runs first (a failure stops it before pytest)
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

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

# prints the first candidate that really is Python $(PY_VERSION) (pyenv's shims exist but fail when the
# version is not selected, so every candidate is run)
define FIND_PYTHON
want=$(PY_VERSION); \
ok() { "$$1" -c "import sys; sys.exit(0 if '%d.%d' % sys.version_info[:2] == '$$want' else 1)" >/dev/null 2>&1; }; \
pyenv_root=$$(pyenv root 2>/dev/null || echo "$${PYENV_ROOT:-$$HOME/.pyenv}"); \
for c in "python$$want" $$(ls -d "$$pyenv_root"/versions/$$want*/bin/python$$want 2>/dev/null | sort -rV) \
         $$(command -v uv >/dev/null 2>&1 && uv python find "$$want" 2>/dev/null); do \
  if ok "$$c"; then command -v "$$c" || echo "$$c"; exit 0; fi; \
done; exit 1
endef

$(PY):
	@py="$(PYTHON)"; \
	if [ -z "$$py" ]; then \
	  py=$$( $(FIND_PYTHON) ) || { echo "make: no working Python $(PY_VERSION) found (tried python$(PY_VERSION), pyenv's versions/$(PY_VERSION)*, uv python find $(PY_VERSION)); install one or set PYTHON=/path/to/python$(PY_VERSION)" >&2; exit 1; }; \
	fi; \
	"$$py" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else "UniDex'"'"'s development venv needs Python >= 3.12 (lerobot 0.6); set PYTHON=python3.12")' || exit 1; \
	echo "creating $(VENV) with $$py ($$("$$py" -c 'import platform; print(platform.python_version())'))"; \
	"$$py" -m venv $(VENV)

# the list of plugin folders is part of the stamp, so a new plugin triggers a re-install
$(STAMP): $(PY) $(MANIFESTS) Makefile
	$(PY) -m pip install --quiet $(TORCH_PIP_ARGS) -e ".[$(FIRST_EXTRAS)]"
	$(PY) -m pip install --quiet -e ".[all,dev,$(FIRST_EXTRAS)]" $(foreach p,$(PLUGINS),-e "$(p)")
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
