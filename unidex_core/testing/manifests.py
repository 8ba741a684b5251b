"""The hand manifests a plugin project declares, as the registry loads them once it is installed."""

from __future__ import annotations

import sys
from pathlib import Path

from unidex_core.errors import SpecError
from unidex_core.registry import MANIFEST_GROUP, HandManifest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["manifest_plugins"]


def manifest_plugins(pyproject: str | Path) -> list[HandManifest]:
    """One :class:`~unidex_core.registry.HandManifest` plugin per entry point of the
    ``unidex.manifests`` group in ``pyproject`` (``[project.entry-points."unidex.manifests"]``),
    named like the entry point, for ``unidex_registry(*plugins)`` in a plugin's own tests.

    The packages they name are read when the registry collects them: the project must be
    installed, or its package folder on ``sys.path`` (e.g. ``monkeypatch.syspath_prepend("src")``).

    Raises:
        SpecError: the file is unreadable or declares no hand manifest.
    """
    path = Path(pyproject)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise SpecError(str(path), f"cannot read the project file ({err})") from err
    dist = data.get("project", {}).get("name")
    eps = data.get("project", {}).get("entry-points", {}).get(MANIFEST_GROUP, {})
    if not eps:
        raise SpecError(str(path), f'declares no hand manifest: add [project.entry-points."{MANIFEST_GROUP}"] '
                                   'with e.g. my_hand = "my_hand_package:hand.toml"')
    return [HandManifest(value, name=name, distribution=dist) for name, value in sorted(eps.items())]
