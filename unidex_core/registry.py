"""Plugin discovery (entry points) and the registry of hands, sources and policies.

Two entry-point groups:
    ``unidex``: a module (or object) implementing hooks (:mod:`unidex_core.hookspecs`).
    ``unidex.manifests``: a hand manifest, ``name = "package:file.toml"`` (a TOML resource of the
    package, read through :mod:`importlib.resources`): a hand plugin without Python. It is
    registered as a :class:`HandManifest` plugin, through the same ``register_hands`` path.

Nothing is loaded at import. The first call to :func:`get_registry` discovers the installed
plugins, isolates the ones that fail (recorded in :attr:`Registry.failures`, shown by
``unidex plugins`` and ``unidex doctor``) and collects what the others register.

Environment:
    ``UNIDEX_LOAD_PLUGINS``: comma-separated allow-list of entry-point or distribution names to
    load; an empty string loads none. Unset: load every installed plugin.
"""

from __future__ import annotations

import os
import sys
import threading
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Generic, TypeVar

import pluggy

from unidex_core import hookspecs
from unidex_core.errors import DuplicateNameError, SpecError, UnidexError, UnknownNameError
from unidex_core.specs import HandSpec, PolicySpec, SourceOffsets, SourceSpec, load_hand_manifest

__all__ = [
    "ENV_ALLOW",
    "MANIFEST_GROUP",
    "HandManifest",
    "PluginFailure",
    "PluginInfo",
    "Registry",
    "get_registry",
    "reset_registry",
    "get_hand",
    "get_source",
    "get_policy",
    "discovery_blocked",
]

ENV_ALLOW = "UNIDEX_LOAD_PLUGINS"
MANIFEST_GROUP = f"{hookspecs.PROJECT}.manifests"
T = TypeVar("T", HandSpec, SourceSpec, PolicySpec)


class HandManifest:
    """A plugin that is one hand manifest: an entry point of :data:`MANIFEST_GROUP`.

    Its ``register_hands`` hook loads ``value`` (``"package:file.toml"``) with
    :func:`~unidex_core.specs.load_hand_manifest`; the registry then treats it like any plugin
    (failures isolated, the spec stamped with the entry-point and distribution names).
    """

    def __init__(self, value: str, name: str | None = None, distribution: str | None = None):
        self.value = value
        self.__name__ = name or value  # the name unidex_registry() and pluggy use when none is given
        self.distribution = distribution

    def __repr__(self) -> str:
        return f"HandManifest({self.value!r})"

    @hookspecs.hookimpl
    def register_hands(self, register: hookspecs.RegisterHand) -> None:
        register(load_hand_manifest(self.value, what=f"entry point '{self.__name__}' (group {MANIFEST_GROUP}) "
                                                     f"of distribution {self.distribution or 'unknown'}"))


@dataclass(frozen=True)
class PluginFailure:
    """A plugin that could not be loaded or whose hook raised."""

    name: str
    distribution: str | None
    stage: str  # "import", "validate", "register_hands", ...
    error: str
    traceback: str = ""


@dataclass(frozen=True)
class PluginInfo:
    name: str
    distribution: str | None
    version: str | None
    hooks: tuple[str, ...]
    provides: dict[str, tuple[str, ...]] = field(default_factory=dict)


class _Table(Generic[T]):
    def __init__(self, kind: str):
        self.kind = kind
        self.items: dict[str, T] = {}

    def add(self, spec: T, plugin: str, dist: str | None) -> None:
        if spec.name in self.items:
            first = self.items[spec.name]
            raise DuplicateNameError(
                self.kind, spec.name, _who(first.plugin, first.distribution), _who(plugin, dist)
            )
        self.items[spec.name] = spec.model_copy(update={"plugin": plugin, "distribution": dist})

    def get(self, name: str) -> T:
        try:
            return self.items[name]
        except KeyError:
            raise UnknownNameError(self.kind, name, self.items) from None

    def names(self) -> list[str]:
        return sorted(self.items)


def _who(plugin: str | None, dist: str | None) -> str:
    return f"plugin '{plugin}' (distribution {dist or 'unknown'})"


_HOOK_OF = {HandSpec: "register_hands", SourceSpec: "register_sources", PolicySpec: "register_policies"}


def _wrong_kind(plugin: str, hook_name: str, spec: object, expected: type) -> str:
    """The error of a ``register(spec)`` call given something other than the hook's spec model."""
    got = type(spec).__name__
    name = getattr(spec, "name", None)
    msg = (f"plugin '{plugin}': the register() of {hook_name} takes a {expected.__name__}, "
           f"got {got}{f' {name!r}' if isinstance(name, str) else ''}")
    right = next((h for cls, h in _HOOK_OF.items() if isinstance(spec, cls)), None)
    return msg + (f"; register a {got} from the {right} hook" if right else "")


def _stager(staged: list[T], expected: type[T], plugin: str, hook_name: str) -> Callable[[T], None]:
    """The ``register`` a hook is called with: appends a spec of the hook's kind to ``staged``, refuses others."""

    def register(spec: T) -> None:
        if not isinstance(spec, expected):
            raise TypeError(_wrong_kind(plugin, hook_name, spec, expected))
        staged.append(spec)

    return register


def discovery_blocked() -> bool:
    """Entry-point discovery is off inside the project's own unit tests (``sys._unidex_testing``)."""
    return bool(getattr(sys, "_unidex_testing", False))


class Registry:
    """What the loaded plugins registered, plus the plugins that failed."""

    def __init__(self) -> None:
        self.pm = pluggy.PluginManager(hookspecs.PROJECT)
        self.pm.add_hookspecs(hookspecs)
        self.hands: _Table[HandSpec] = _Table("hand")
        self.sources: _Table[SourceSpec] = _Table("source")
        self.policies: _Table[PolicySpec] = _Table("policy")
        self.failures: list[PluginFailure] = []
        self._dists: dict[str, tuple[str | None, str | None]] = {}
        self._entry_points: set[str] = set()  # plugin names that are entry-point names

    # -- loading --------------------------------------------------------------------------------
    def add_plugin(self, plugin: Any, name: str, distribution: str | None = None, version: str | None = None) -> bool:
        """Register ``plugin`` (a module or object with hookimpls). Returns False if it failed validation.

        A :class:`HandManifest` brings its own distribution name when none is given."""
        if distribution is None and isinstance(plugin, HandManifest):
            distribution = plugin.distribution
        try:
            self.pm.register(plugin, name=name)
            self.pm.check_pending()
        except (pluggy.PluginValidationError, ValueError) as err:
            if self.pm.is_registered(plugin):
                self.pm.unregister(plugin)
            self.failures.append(PluginFailure(name, distribution, "validate", str(err)))
            return False
        self._dists[name] = (distribution, version)
        return True

    def discover(self, allow: Iterable[str] | None = None) -> None:
        """Load every entry point of the ``unidex`` and ``unidex.manifests`` groups (restricted to
        ``allow`` when given). Entry-point names are plugin names, one namespace for both groups."""
        allowed = set(allow) if allow is not None else None
        eps = sorted([*metadata.entry_points(group=hookspecs.PROJECT), *metadata.entry_points(group=MANIFEST_GROUP)],
                     key=lambda e: (e.name, e.group))
        for ep in eps:
            dist = ep.dist.name if ep.dist is not None else None
            version = ep.dist.version if ep.dist is not None else None
            if allowed is not None and ep.name not in allowed and (dist not in allowed):
                continue
            if self.pm.has_plugin(ep.name):
                first = self._dists.get(ep.name, (None, None))[0]
                self.failures.append(
                    PluginFailure(ep.name, dist, "import",
                                  f"entry point name '{ep.name}' is already used by distribution {first}")
                )
                continue
            try:
                # a manifest is not imported here: its package is read when its hook runs
                obj = HandManifest(ep.value, ep.name, dist) if ep.group == MANIFEST_GROUP else ep.load()
            except Exception as err:  # a broken plugin must not break the others
                self.failures.append(
                    PluginFailure(ep.name, dist, "import", f"{type(err).__name__}: {err}", traceback.format_exc())
                )
                continue
            if self.add_plugin(obj, ep.name, dist, version):
                self._entry_points.add(ep.name)

    def collect(self) -> None:
        """Call the register hooks of every registered plugin, one at a time, isolating failures.

        A duplicate name is not isolated: it raises :class:`DuplicateNameError` naming both plugins.
        A spec of the wrong kind (a :class:`SourceSpec` given to ``register_hands``' ``register``) is a
        :class:`TypeError` of that plugin, recorded as its failure; mypy reports it already where the
        hook is annotated (``register: RegisterHand``, see :mod:`unidex_core.hookspecs`).
        """
        self._collect("register_hands", self.hands, HandSpec)
        self._collect("register_sources", self.sources, SourceSpec)
        self._collect("register_policies", self.policies, PolicySpec)
        self._add_source_offsets()

    def _collect(self, hook_name: str, table: _Table[T], expected: type[T]) -> None:
        hook = getattr(self.pm.hook, hook_name)
        for impl in hook.get_hookimpls():  # registration order (pluggy lists them so; it calls LIFO)
            pname = self.pm.get_name(impl.plugin) or "?"
            dist = self._dists.get(pname, (None, None))[0]
            staged: list[T] = []
            try:
                impl.function(register=_stager(staged, expected, pname, hook_name))
                if hook_name == "register_sources":
                    self._check_source_id(pname, staged)
            except Exception as err:
                self.failures.append(
                    PluginFailure(pname, dist, hook_name, f"{type(err).__name__}: {err}", traceback.format_exc())
                )
                continue
            for spec in staged:
                table.add(spec, pname, dist)

    def _add_source_offsets(self) -> None:
        """Hand each installed hand the offsets installed sources contribute for it
        (:attr:`SourceSpec.hand_offsets` -> :attr:`HandSpec.source_offsets`; the rule that picks one
        is :meth:`HandSpec.resolve_offset`). Entries for hands that are not installed are unused."""
        for sname in self.sources.names():
            src = self.sources.items[sname]
            for hname, offsets in sorted(src.hand_offsets.items()):
                hand = self.hands.items.get(hname)
                if hand is None:
                    continue
                extra = sorted(set(offsets) - set(hand.sides))
                if extra:
                    self.failures.append(PluginFailure(
                        src.plugin or sname, src.distribution, "hand_offsets",
                        f"source '{sname}' gives offsets for side(s) {extra} of hand '{hname}', which has "
                        f"only {', '.join(sorted(hand.sides))}; those entries are ignored"))
                kept = {s: o for s, o in offsets.items() if s in hand.sides}
                if kept:
                    given = SourceOffsets(by=f"source '{sname}' ({_who(src.plugin, src.distribution)})", sides=kept)
                    self.hands.items[hname] = hand.model_copy(
                        update={"source_offsets": {**hand.source_offsets, sname: given}})

    def _check_source_id(self, plugin: str, staged: Sequence[HandSpec | SourceSpec | PolicySpec]) -> None:
        """A source's id has one owner, its spec's ``name``: a plugin loaded from an entry point that
        registers one source must be that entry point's name too (readers take ``NAME = SPEC.name``)."""
        if plugin in self._entry_points and len(staged) == 1 and staged[0].name != plugin:
            dist = self._dists.get(plugin, (None, None))[0] or "unknown"
            raise SpecError(f"entry point '{plugin}' (distribution {dist})",
                            f"registers source '{staged[0].name}'; the names must agree: rename the entry point "
                            f"to '{staged[0].name}' under [project.entry-points.unidex] in pyproject.toml, "
                            f"or the spec's name to '{plugin}'")

    # -- queries --------------------------------------------------------------------------------
    def plugins(self) -> list[PluginInfo]:
        out = []
        for plugin in self.pm.get_plugins():
            name = self.pm.get_name(plugin) or "?"
            dist, version = self._dists.get(name, (None, None))
            hooks = tuple(sorted(h.name for h in self.pm.get_hookcallers(plugin) or []))
            provides = {
                kind: tuple(sorted(n for n, s in table.items.items() if s.plugin == name))
                for kind, table in (("hands", self.hands), ("sources", self.sources), ("policies", self.policies))
            }
            out.append(PluginInfo(name, dist, version, hooks, {k: v for k, v in provides.items() if v}))
        return sorted(out, key=lambda p: p.name)

    def detect_source(self, path) -> str | None:
        return self.pm.hook.detect_source(path=path)


_lock = threading.Lock()
_registry: Registry | None = None


def build_registry(discover: bool | None = None, allow: Iterable[str] | None = None,
                   extra_plugins: Iterable[tuple[str, Any]] = ()) -> Registry:
    """Build a fresh registry.

    Args:
        discover: load entry points; default: yes, unless :func:`discovery_blocked`.
        allow: allow-list of plugin/distribution names; default: from ``UNIDEX_LOAD_PLUGINS``.
        extra_plugins: ``(name, plugin)`` pairs registered directly (tests, embedding apps).
    """
    reg = Registry()
    if discover is None:
        discover = not discovery_blocked()
    if allow is None and ENV_ALLOW in os.environ:
        allow = [s.strip() for s in os.environ[ENV_ALLOW].split(",") if s.strip()]
    if discover:
        reg.discover(allow)
    for name, plugin in extra_plugins:
        reg.add_plugin(plugin, name)
    reg.collect()
    return reg


def get_registry() -> Registry:
    """The process-wide registry, built on first use."""
    global _registry
    with _lock:
        if _registry is None:
            _registry = build_registry()
        return _registry


def set_registry(reg: Registry | None) -> Registry | None:
    """Replace the process-wide registry (tests); returns the previous one."""
    global _registry
    with _lock:
        prev, _registry = _registry, reg
        return prev


def reset_registry() -> None:
    set_registry(None)


def get_hand(name: str) -> HandSpec:
    return get_registry().hands.get(name)


def get_source(name: str) -> SourceSpec:
    return get_registry().sources.get(name)


def get_policy(name: str) -> PolicySpec:
    return get_registry().policies.get(name)


_ = UnidexError  # re-exported for callers catching registry errors
