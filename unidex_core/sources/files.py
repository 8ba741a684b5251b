"""Finding and reading a source's files: text files with clear errors, folder walks, numbered frame files."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from unidex_core.errors import InputError

__all__ = ["read_text_file", "read_json_file", "walk_dirs", "subdirs", "numbered_files"]

def read_text_file(path: str | Path, missing: str = "") -> str:
    """The UTF-8 text of a source file.

    Raises:
        InputError: ``{path} is missing`` (with ``missing``, what the file should hold, in parentheses) or
            ``{path}: cannot read (...)``.
    """
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path} is missing" + (f" ({missing})" if missing else "")) from None
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror})") from err


def read_json_file(path: str | Path, missing: str = "") -> Any:
    """The parsed JSON of a source file.

    Raises:
        InputError: as :func:`read_text_file`, or ``{path}: not valid JSON (...)``.
    """
    text = read_text_file(path, missing)
    try:
        return json.loads(text)
    except ValueError as err:
        raise InputError(f"{path}: not valid JSON ({err})") from None


def walk_dirs(root: str | Path, max_depth: int) -> Iterator[Path]:
    """Folders under ``root`` (itself first) down to ``max_depth`` levels, depth-first in name order.

    Hidden folders (``.name``) and unreadable ones are skipped; symlinked folders are followed.
    """
    stack = [(Path(root), 0)]
    while stack:
        d, depth = stack.pop()
        yield d
        if depth >= max_depth:
            continue
        try:
            subs = sorted((e for e in os.scandir(d) if not e.name.startswith(".") and e.is_dir()),
                          key=lambda e: e.name, reverse=True)
        except OSError:
            continue
        stack.extend((Path(e.path), depth + 1) for e in subs)


def subdirs(folder: str | Path, pattern: re.Pattern[str] | None = None) -> list[Path]:
    """The folders directly in ``folder`` (whose names ``pattern`` matches, when given), sorted; ``[]`` for a
    missing or unreadable folder. Symlinked folders count; hidden ones are not skipped."""
    try:
        with os.scandir(folder) as it:
            return sorted(Path(e.path) for e in it if e.is_dir() and (pattern is None or pattern.match(e.name)))
    except OSError:
        return []


def numbered_files(folder: str | Path | None, exts: str | tuple[str, ...]) -> dict[int, Path]:
    """``{frame number: file}`` for the files ``<digits>.<ext>`` in ``folder`` (zero padded or not).

    ``exts`` is one extension or several (lower case, without the dot); a missing or unreadable
    folder gives ``{}``. The first file found wins when two share a number (``1.png``, ``001.png``).
    """
    if folder is None:
        return {}
    wanted = (exts,) if isinstance(exts, str) else tuple(exts)
    out: dict[int, Path] = {}
    try:
        with os.scandir(folder) as it:
            for e in it:
                stem, dot, suffix = e.name.rpartition(".")
                if dot and suffix.lower() in wanted and stem.isdigit() and e.is_file():
                    out.setdefault(int(stem), Path(e.path))
    except OSError:
        return {}
    return out
