"""pytest plugin (entry point ``pytest11: unidex``) for plugin authors.

Fixtures:
    ``unidex_registry``: a callable ``(*plugins, discover=False) -> Registry`` that builds an isolated
    registry from in-process plugin objects and installs it as the process-wide registry for the
    test (restored afterwards).
"""

from __future__ import annotations

import pytest


@pytest.fixture
def unidex_registry():
    from unidex_core import registry as _reg

    previous = _reg.set_registry(None)

    def make(*plugins, discover: bool = False, allow=None):
        named = [(getattr(p, "__name__", type(p).__name__), p) for p in plugins]
        reg = _reg.build_registry(discover=discover, allow=allow, extra_plugins=named)
        _reg.set_registry(reg)
        return reg

    try:
        yield make
    finally:
        _reg.set_registry(previous)
