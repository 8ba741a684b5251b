"""Error classes that teach: every message names what was wrong and what would have been valid."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "UnidexError",
    "UnknownNameError",
    "DuplicateNameError",
    "SpecError",
    "MissingDependencyError",
    "InputError",
]


class UnidexError(Exception):
    """Root of every error the library raises on purpose.

    The CLI prints ``str(err)`` as one line and exits non-zero; anything else is a bug.
    """


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest choice, or ``""``."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


class UnknownNameError(UnidexError, KeyError):
    """A hand, source, policy or side name that is not registered."""

    def __init__(self, kind: str, name: str, choices: Iterable[str], context: str = ""):
        self.kind, self.name, self.choices = kind, name, sorted(choices)
        listed = ", ".join(self.choices) if self.choices else "(none installed)"
        plural = kind[:-1] + "ies" if kind.endswith("y") else kind + "s"
        where = f" {context}" if context else ""
        msg = f"Unknown {kind} '{name}'{where}. Registered {plural}: {listed}{did_you_mean(name, self.choices)}"
        super().__init__(msg)

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class DuplicateNameError(UnidexError):
    """Two plugins registered the same name."""

    def __init__(self, kind: str, name: str, first: str, second: str):
        self.kind, self.name, self.first, self.second = kind, name, first, second
        super().__init__(
            f"{kind} '{name}' is registered twice: by {first} and by {second}. "
            f"Uninstall one of them, or restrict loading with UNIDEX_LOAD_PLUGINS."
        )


class SpecError(UnidexError, ValueError):
    """A declarative spec (hand TOML, URDF, calibration) is invalid.

    Args:
        where: the file (and field) at fault.
        problems: one line per problem, each naming the field, the value and what was expected.
    """

    def __init__(self, where: str, problems: list[str] | str):
        self.where = where
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__(f"{where}: " + "; ".join(self.problems))


class MissingDependencyError(UnidexError, ImportError):
    """An optional dependency is needed for this operation."""

    def __init__(self, package: str, extra: str | None, purpose: str, install: str | None = None):
        self.package, self.extra = package, extra
        how = install or f"install it with: pip install 'unidex-core[{extra}]'"
        super().__init__(f"{purpose} requires '{package}'; {how}")


class InputError(UnidexError, ValueError):
    """Bad user input (files, arrays, arguments): the message names the file/field and valid choices."""
