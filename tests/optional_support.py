"""Optional test dependencies that CI must have: a skip locally, a failure under ``CI=true``.

The cross-checks against independent implementations (smplx's MANO, PyAV's MP4 encoder) live in the
``dev`` extra of pyproject.toml, which ``make test`` installs. Where one is missing the check skips on a
developer's machine, but with ``CI`` set (``CI=true``, as CI services export it) the skip becomes a
failure, so CI cannot go green without running them.
"""

from __future__ import annotations

import importlib
import os

import pytest

__all__ = ["in_ci", "require_optional"]


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


def require_optional(module: str, reason: str):
    """Import ``module``; when that fails, skip the test, or fail it when running under CI."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        msg = f"{reason} ({module}: {exc}; install the dev extra: pip install -e '.[dev]')"
        if in_ci():
            pytest.fail(f"{msg}; CI is set, so this is a failure, not a skip", pytrace=False)
        pytest.skip(msg)
