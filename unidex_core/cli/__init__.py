"""The ``unidex`` command line: thin commands over the library.

Errors are one line and a non-zero exit; ``--debug`` shows the traceback instead.
Shell completion (click): ``eval "$(_UNIDEX_COMPLETE=bash_source unidex)"`` (zsh_source, fish_source).
"""

from __future__ import annotations

from unidex_core.cli._app import cli, main

__all__ = ["cli", "main"]
