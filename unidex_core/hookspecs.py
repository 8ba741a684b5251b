"""The plugin contract: every hook a UniDex plugin can implement.

Plugins are modules (or objects) exposed through the ``unidex`` entry-point group::

    [project.entry-points.unidex]
    h2o = "unidex_sources.h2o"

and implement hooks with :data:`hookimpl` (below). A hand needs no Python: an entry point of the
``unidex.manifests`` group names its manifest (``acme = "acme_hands:hand.toml"``), which the registry
loads as a :class:`unidex_core.registry.HandManifest` plugin through the same ``register_hands`` hook
(the first-party hands are such manifests). A hand registered from Python::

    from unidex_core import hookimpl
    from unidex_core.hookspecs import RegisterHand

    @hookimpl
    def register_hands(register: RegisterHand) -> None:
        register(load_hand_spec(Path(__file__).with_name("hand.toml")))

First-party hands, sources and policies are registered exactly the same way. Annotate ``register``
with its hook's protocol (:class:`RegisterHand`, :class:`RegisterSource`, :class:`RegisterPolicy`):
mypy then reports a spec of the wrong kind (a ``SourceSpec`` given to ``register_hands``), which
the registry refuses at run time too, as a ``TypeError`` naming the plugin.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import pluggy

if TYPE_CHECKING:
    import click

    from unidex_core.specs import HandSpec, PolicySpec, SourceSpec

PROJECT = "unidex"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

__all__ = ["PROJECT", "hookspec", "hookimpl", "RegisterHand", "RegisterSource", "RegisterPolicy"]


class RegisterHand(Protocol):
    def __call__(self, spec: HandSpec) -> None: ...


class RegisterSource(Protocol):
    def __call__(self, spec: SourceSpec) -> None: ...


class RegisterPolicy(Protocol):
    def __call__(self, spec: PolicySpec) -> None: ...


@hookspec
def register_hands(register: RegisterHand) -> None:
    """Register robot hands.

    Called once when the registry is first used. Call ``register(spec)`` with a
    :class:`~unidex_core.specs.HandSpec` (usually from :func:`~unidex_core.specs.load_hand_spec`)
    for each hand the plugin provides. The registry stamps the plugin and distribution name on it
    and rejects a name another plugin already registered.
    """


@hookspec
def register_sources(register: RegisterSource) -> None:
    """Register human-data sources (datasets, capture devices) as :class:`~unidex_core.specs.SourceSpec`."""


@hookspec
def register_policies(register: RegisterPolicy) -> None:
    """Register policy families as :class:`~unidex_core.specs.PolicySpec`."""


@hookspec
def register_commands(cli: click.Group) -> None:
    """Add sub-commands to the ``unidex`` command line (``@cli.command()``)."""


@hookspec(firstresult=True)
def detect_source(path: Path) -> str | None:
    """Return the name of the registered source that can read the folder ``path``, or ``None``.

    The first plugin that answers wins (``unidex detect DIR``).
    """
