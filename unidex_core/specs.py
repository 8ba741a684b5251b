"""Declarative, validated specs for hands, sources and policies (frozen pydantic models).

A hand is described by one TOML manifest next to its URDFs (see ``docs/plugins.md``); mimic
relations, joint limits and the actuated-joint order are *not* repeated there: they are read
from the URDF, the one source of truth. Fields of a side (:class:`HandSide`) written at the top
level of the manifest are shared by every side; a ``[sides.<side>]`` table overrides them
(:func:`merge_shared_side_fields`).
"""

from __future__ import annotations

import importlib
import math
import re
import sys
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal, NamedTuple

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from unidex_core.errors import SpecError
from unidex_core.faas import EXTRA_SLOTS, FINGERS, RESERVED_SLOTS, SIDE_ORDER, SLOTS_PER_HAND, finger_of_slot
from unidex_core.hookspecs import RegisterSource, hookimpl
from unidex_core.urdf_info import UrdfInfo, read_urdf_info

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "Side",
    "SIDES",
    "Offset",
    "FaasJoint",
    "HandSide",
    "HandSpec",
    "SourceSpec",
    "PolicySpec",
    "OffsetOrigin",
    "SourceOffsets",
    "load_hand_spec",
    "load_hand_manifest",
    "merge_shared_side_fields",
    "format_validation_error",
    "import_object",
    "source_plugin_hooks",
]

Side = Literal["left", "right"]
SIDES: tuple[Side, Side] = SIDE_ORDER  # the FAAS order (right first), owned by unidex_core.faas
_ID = re.compile(r"^[a-z][a-z0-9_-]*$")


def _check_id(v: str) -> str:
    if not _ID.match(v):
        raise ValueError(f"'{v}' is not a lower-case id (letters, digits, '-', '_')")
    return v


Id = Annotated[str, AfterValidator(_check_id)]
"""A registry name: lower-case letters, digits, '-' and '_', starting with a letter."""


def _all_known(values: tuple[str, ...], valid: tuple[str, ...], noun: str) -> tuple[str, ...]:
    """``values``, or ``ValueError("unknown <noun>(s) [...]; valid: ...")`` naming those not in ``valid``."""
    bad = [x for x in values if x not in valid]
    if bad:
        raise ValueError(f"unknown {noun}(s) {bad}; valid: {', '.join(valid)}")
    return values


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class _PluginSpec(_Frozen):
    """What every registered spec (hand, source, policy) has: its id, its names, and who registered it."""

    name: Id
    display_name: str
    description: str = ""
    plugin: str | None = None
    """The plugin that registered it (set by the registry)."""
    distribution: str | None = None
    """The installed distribution of that plugin (set by the registry)."""


class Offset(_Frozen):
    """A rigid offset given as translation (metres) and fixed-axis roll-pitch-yaw (radians).

    ``rpy`` follows the URDF convention: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
    """

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def as_vector(self) -> tuple[float, float, float, float, float, float]:
        return (*self.xyz, *self.rpy)

    @classmethod
    def from_vector(cls, v: Any) -> Offset:
        v = [float(x) for x in v]
        if len(v) != 6:
            raise SpecError("offset", f"expected 6 numbers (x y z roll pitch yaw), got {len(v)}")
        return cls(xyz=tuple(v[:3]), rpy=tuple(v[3:]))

    def matrix(self):
        """The 4x4 homogeneous transform (numpy float64)."""
        from unidex_core.geometry import transform_from_xyz_rpy

        return transform_from_xyz_rpy(self.xyz, self.rpy)


class FaasJoint(_Frozen):
    """Where one actuated joint goes in the 32 FAAS joint slots: ``value = scale * q + offset``."""

    slot: int = Field(ge=0, lt=SLOTS_PER_HAND)
    scale: float = 1.0
    offset: float = 0.0

    @field_validator("slot")
    @classmethod
    def _not_reserved(cls, v: int) -> int:
        if v in RESERVED_SLOTS:
            raise ValueError(f"slot {v} is reserved (27-31 are kept for future hands)")
        return v

    @field_validator("scale")
    @classmethod
    def _nonzero(cls, v: float) -> float:
        if v == 0 or not math.isfinite(v):
            raise ValueError(f"scale must be finite and non-zero, got {v}")
        return v


class HandSide(_Frozen):
    """One side (left or right) of a hand."""

    urdf: str
    """URDF file, relative to the hand's asset folder. Its root link is the hand's base link."""
    fingertip_links: tuple[str, ...]
    """Fingertip links in the hand's finger order (thumb -> little), decided by where the finger sits."""
    faas: dict[str, FaasJoint]
    """Every actuated joint (mimic joints included) -> its FAAS slot, scale and offset."""
    R_wrist_canonical: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    """Rotation (rows) of the canonical FAAS wrist frame in the wrist link's frame."""
    retarget: dict[str, Offset]
    """Dummy-base offset ``T_hand_base`` per source id (``default`` for any other source)."""

    @field_validator("R_wrist_canonical")
    @classmethod
    def _rotation(cls, v):
        if len(v) != 3 or any(len(r) != 3 for r in v):
            raise ValueError("must be a 3x3 matrix given as 3 rows")
        import numpy as np

        R = np.asarray(v, dtype=float)
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError(f"is not a rotation matrix (R R^T != I or det < 0): {v}")
        return v

    @field_validator("retarget")
    @classmethod
    def _default_offset(cls, v: dict[str, Offset]):
        if "default" not in v:
            raise ValueError(f"needs a 'default' entry; has: {sorted(v)}")
        return v

    @model_validator(mode="after")
    def _slots_unique(self) -> HandSide:
        seen: dict[int, str] = {}
        for joint, fj in self.faas.items():
            if fj.slot in seen:
                raise ValueError(f"faas: joints '{seen[fj.slot]}' and '{joint}' both use slot {fj.slot}")
            seen[fj.slot] = joint
        return self

    def offset_for(self, source: str | None) -> Offset:
        """The hand's own dummy-base offset for ``source`` (its ``default`` entry when it declares none).

        Offsets a source contributes are not seen here: :meth:`HandSpec.resolve_offset` is the rule.
        """
        if source is not None and source in self.retarget:
            return self.retarget[source]
        return self.retarget["default"]


class OffsetOrigin(NamedTuple):
    """A dummy-base offset and where it comes from (:meth:`HandSpec.offset_origin`)."""

    offset: Offset
    by: str
    """``hand 'NAME'``, or the contributing source's :attr:`SourceOffsets.by`."""
    entry: str | None
    """The hand's ``retarget`` entry used (the source id or ``default``); ``None`` when a source gave it."""

    def describe(self) -> str:
        """``hand 'NAME' entry 'KEY'`` or ``source 'ID' (plugin ..., distribution ...)``."""
        return f"{self.by} entry '{self.entry}'" if self.entry is not None else self.by


class SourceOffsets(_Frozen):
    """Dummy-base offsets one source contributes for one hand (set by the registry from
    :attr:`SourceSpec.hand_offsets`)."""

    by: str
    """Who contributed them, e.g. ``source 'foo' (distribution unidex-sources-foo)``."""
    sides: dict[Side, Offset]


class HandSpec(_PluginSpec):
    """Everything the library knows about one robot hand, both sides."""

    vendor: str
    license: str
    """SPDX identifier of the hand description's licence."""
    upstream: str
    """Where the kinematic figures come from (repository and commit)."""
    fingers: tuple[str, ...]
    """The fingers this hand has, a sub-sequence of thumb, index, middle, ring, little."""
    wrist_link: str
    sides: dict[Side, HandSide]
    asset_dir: str
    """Absolute folder the side's ``urdf`` paths are relative to (set by the loader)."""
    source_file: str = "<memory>"
    source_offsets: dict[str, SourceOffsets] = {}
    """Offsets installed sources contribute for this hand, by source id (set by the registry, not
    by the manifest). The hand's own ``retarget`` entry for a source wins over them."""

    @field_validator("fingers")
    @classmethod
    def _fingers(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        _all_known(v, FINGERS, "finger")
        if list(v) != [f for f in FINGERS if f in v]:
            raise ValueError(f"must be in the order {', '.join(FINGERS)}; got {list(v)}")
        return v

    @field_validator("sides")
    @classmethod
    def _some_side(cls, v):
        if not v:
            raise ValueError("needs at least one of 'left', 'right'")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> HandSpec:
        for side, hs in self.sides.items():
            if len(hs.fingertip_links) != len(self.fingers):
                raise ValueError(
                    f"sides.{side}.fingertip_links has {len(hs.fingertip_links)} entries but fingers "
                    f"lists {len(self.fingers)} ({', '.join(self.fingers)})"
                )
            driven = sorted(
                {finger_of_slot(fj.slot) for fj in hs.faas.values() if fj.slot not in EXTRA_SLOTS},
                key=FINGERS.index,
            )
            if tuple(driven) != self.fingers:
                raise ValueError(
                    f"sides.{side}.fingertip_links has {len(hs.fingertip_links)} entries but sides.{side}.faas "
                    f"drives {len(driven)} fingers ({', '.join(driven)})"
                )
        return self

    def __hash__(self) -> int:  # dict fields are unhashable; identity of a spec is its file
        return hash((self.name, self.source_file, self.asset_dir, self.plugin))

    # --- lazily derived facts (cheap: stdlib XML only) -------------------------------------------
    def urdf_path(self, side: Side) -> Path:
        return Path(self.asset_dir) / self.side(side).urdf

    def side(self, side: str) -> HandSide:
        if side not in self.sides:
            from unidex_core.errors import UnknownNameError

            raise UnknownNameError("side", side, self.sides, context=f"of hand '{self.name}'")
        return self.sides[side]

    def resolve_offset(self, side: str, source: str | None = None, override: Offset | None = None) -> Offset:
        """The dummy-base offset ``T_hand_base`` that applies to ``side`` for data from ``source``.

        The one rule, in order: ``override`` (the user's ``--offset``, a calibration file, a GUI session)
        when given; else the hand's own ``retarget`` entry for ``source``; else the offset the source
        contributes for this hand (:attr:`source_offsets`); else the hand's ``default`` entry.
        """
        return override if override is not None else self.offset_origin(side, source).offset

    def offset_origin(self, side: str, source: str | None = None) -> OffsetOrigin:
        """The offset :meth:`resolve_offset` picks without an override, and where it comes from."""
        hs = self.side(side)
        contributed = self.source_offsets.get(source) if source is not None else None
        if source is not None and source not in hs.retarget and contributed is not None and side in contributed.sides:
            return OffsetOrigin(contributed.sides[side], contributed.by, None)
        entry = source if source is not None and source in hs.retarget else "default"
        return OffsetOrigin(hs.offset_for(source), f"hand '{self.name}'", entry)

    def contributed_offsets(self, side: str) -> dict[str, SourceOffsets]:
        """The offsets installed sources contribute for ``side``, by source id (from :attr:`source_offsets`)."""
        return {k: c for k, c in self.source_offsets.items() if side in c.sides}

    def offset_sources(self, side: str) -> list[str]:
        """The source ids ``side`` has an offset for (its own ``retarget`` entries and the contributed ones), sorted."""
        return sorted(set(self.side(side).retarget) | set(self.contributed_offsets(side)))

    def urdf_info(self, side: Side) -> UrdfInfo:
        return read_urdf_info(self.urdf_path(side))

    def actuated_joints(self, side: Side) -> tuple[str, ...]:
        """All movable joints (mimic included) in URDF order: the order of ``q`` everywhere."""
        return self.urdf_info(side).actuated_joints

    def independent_joints(self, side: Side) -> tuple[str, ...]:
        return self.urdf_info(side).independent_joints

    @cached_property
    def dof(self) -> dict[str, int]:
        """``{"joints": n_actuated, "active": n_independent}`` of the first side."""
        side = next(iter(self.sides))
        info = self.urdf_info(side)
        return {"joints": len(info.actuated_joints), "active": len(info.independent_joints)}

    def check_assets(self) -> list[str]:
        """Cross-check the spec against its URDFs; returns one line per problem (empty = fine)."""
        problems: list[str] = []
        for side, hs in self.sides.items():
            try:
                info = self.urdf_info(side)
            except SpecError as err:
                problems.append(str(err))
                continue
            for link in (*hs.fingertip_links, self.wrist_link):
                if link not in info.links:
                    problems.append(f"sides.{side}: link '{link}' is not in {hs.urdf}")
            act = set(info.actuated_joints)
            missing = [j for j in info.actuated_joints if j not in hs.faas]
            extra = [j for j in hs.faas if j not in act]
            if missing:
                problems.append(f"sides.{side}.faas misses actuated joint(s) {missing} of {hs.urdf}")
            if extra:
                problems.append(f"sides.{side}.faas names joint(s) {extra} that are not actuated in {hs.urdf}")
            for name, (lo, hi) in info.limits().items():
                if not (math.isfinite(lo) and math.isfinite(hi)):
                    problems.append(f"sides.{side}: joint '{name}' has an infinite limit in {hs.urdf}")
        return problems


class SourceSpec(_PluginSpec):
    """A human-data source (a dataset reader or a capture device)."""

    modalities: tuple[str, ...] = ()
    """Any of rgb, depth, hands, mask, language."""
    homepage: str = ""
    license: str = ""
    reader: str
    """``"module:attr"`` of the reader factory, imported only when the source is used."""
    crop_box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    """Point-cloud crop ``(lo, hi)`` in the source camera's OpenCV frame, metres (``None``: no crop)."""
    synthetic: str | None = None
    """Optional ``"module:attr"`` of ``write(recording, root) -> Path`` that stores a
    :class:`unidex_core.synthetic.SyntheticRecording` in this source's own layout. ``unidex demo`` converts
    what it writes, and the conformance kit (:func:`unidex_core.testing.check_source`, ``unidex validate-plugin``)
    runs the reader on it and compares what it reads with the recording."""
    hand_offsets: dict[Id, dict[Side, Offset]] = {}
    """Dummy-base offsets for data of this source on hands it knows: hand name -> side -> offset.
    Used for a hand whose manifest has no ``retarget`` entry for this source (the hand's own entry
    wins; see :meth:`HandSpec.resolve_offset`); entries for hands that are not installed are unused."""

    def load(self) -> Any:
        return import_object(self.reader, f"source '{self.name}'")


def source_plugin_hooks(spec: SourceSpec, detect: str | None = None) -> tuple[
        Callable[[RegisterSource], None], Callable[[Path], str | None]]:
    """The ``register_sources`` and ``detect_source`` hooks of a plugin that provides the one source ``spec``.

    ``register_sources`` registers ``spec``. ``detect_source(path)`` answers ``spec.name`` when the folder holds
    this source, else ``None``: ``detect`` (``"module:attr"`` of a ``path -> bool`` function) decides, or, without
    it, ``can_read`` of the reader made without options. Either is imported on the first detection, not before.
    In the plugin's module (pluggy finds hooks by these names)::

        register_sources, detect_source = source_plugin_hooks(SPEC)
    """

    @hookimpl
    def register_sources(register: RegisterSource) -> None:
        register(spec)

    @hookimpl
    def detect_source(path: Path) -> str | None:
        if detect is None:
            found = spec.load()().can_read(Path(path))
        else:
            found = import_object(detect, f"detection of source '{spec.name}'")(Path(path))
        return spec.name if found else None

    return register_sources, detect_source


POLICY_INPUTS = ("pointcloud", "image", "state", "language")
ACTION_SPACES = ("faas", "native")


class PolicyPreset(_Frozen):
    """One named size of a policy family, with its parameter count (computed without building it)."""

    name: Id
    parameters: int
    description: str = ""
    recipe: str = ""


class PolicySpec(_PluginSpec):
    """A policy family (UniDex-VLA, DP, DP3, pi0 ...): cheap metadata, no torch import."""

    inputs: tuple[str, ...] = ()
    """Observation inputs, from ``pointcloud``, ``image``, ``state``, ``language``."""
    action_space: str = "faas"
    """``faas`` (the 82-D unified space) or ``native`` (the hand's own joints and wrist)."""
    presets: tuple[PolicyPreset, ...] = ()
    lerobot_type: str | None = None
    """The LeRobot policy type (``lerobot-train --policy.type=...``), a Python identifier."""
    factory: str
    """``"module:attr"`` of the policy family (:class:`unidex_core.policy.contract.PolicyFamily`),
    imported only when the policy is used."""
    requires: tuple[str, ...] = ()

    @field_validator("inputs")
    @classmethod
    def _inputs(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        return _all_known(v, POLICY_INPUTS, "input")

    @field_validator("action_space")
    @classmethod
    def _space(cls, v: str) -> str:
        if v not in ACTION_SPACES:
            raise ValueError(f"action_space '{v}' is not one of: {', '.join(ACTION_SPACES)}")
        return v

    @field_validator("lerobot_type")
    @classmethod
    def _lerobot_type(cls, v: str | None) -> str | None:
        if v is not None and not v.isidentifier():
            raise ValueError(f"lerobot_type '{v}' must be a Python identifier (e.g. unidex_vla)")
        return v

    def preset(self, name: str) -> PolicyPreset:
        for p in self.presets:
            if p.name == name:
                return p
        raise SpecError(f"policy '{self.name}'", f"unknown preset '{name}'; valid presets: "
                        f"{', '.join(p.name for p in self.presets)}")

    def load(self) -> Any:
        return import_object(self.factory, f"policy '{self.name}'")


def import_object(target: str, what: str) -> Any:
    """Import ``"package.module:attr"`` lazily, with an error that names ``what``."""
    mod_name, _, attr = target.partition(":")
    if not attr:
        raise SpecError(what, f"'{target}' is not of the form 'module:attr'")
    mod = importlib.import_module(mod_name)
    try:
        return getattr(mod, attr)
    except AttributeError as err:
        raise SpecError(what, f"module '{mod_name}' has no attribute '{attr}'") from err


def format_validation_error(err: ValidationError,
                            shared: dict[tuple[str, ...], tuple[str, ...]] | None = None) -> list[str]:
    """Render pydantic errors as ``field.path: message (got value)`` lines.

    Args:
        shared: merged location -> the shared location it came from (see
            :func:`merge_shared_side_fields`); such errors name the shared field, once.
    """
    lines: list[str] = []
    for e in err.errors():
        loc = tuple(str(p) for p in e["loc"])
        where = ".".join(loc) or "(top level)"
        for n in range(len(loc), 0, -1):
            if shared and loc[:n] in shared:
                where = ".".join(shared[loc[:n]] + loc[n:]) + " (shared by the sides)"
                break
        msg = e["msg"].removeprefix("Value error, ")
        got = e.get("input")
        shown = repr(got) if not isinstance(got, dict) and len(repr(got)) < 80 else None
        line = f"{where}: {msg}" + (f" (got {shown})" if shown and e["type"] != "missing" else "")
        if line not in lines:
            lines.append(line)
    return lines


SIDE_FIELDS: tuple[str, ...] = tuple(HandSide.model_fields)
"""The fields of a side; written at a manifest's top level they are shared by its sides."""


def merge_shared_side_fields(data: dict[str, Any]) -> dict[tuple[str, ...], tuple[str, ...]]:
    """Move the side fields written at the top level of a hand manifest into each ``[sides.<side>]``.

    The rule: a side's own value replaces the shared one; for tables (``faas``, ``retarget``) the
    side's table overrides the shared one entry by entry (a joint or a source id), the other
    entries are shared. Sides are the ones the manifest declares with a ``[sides.<side>]`` table.

    Changes ``data`` in place; returns, for error messages, each merged location (e.g.
    ``("sides", "left", "faas", "j1")``) -> the shared location it came from (``("faas", "j1")``).
    """
    shared = {k: data.pop(k) for k in SIDE_FIELDS if k in data}
    sides = data.get("sides")
    origin: dict[tuple[str, ...], tuple[str, ...]] = {}
    if not shared or not isinstance(sides, dict):
        data.update(shared)  # nothing to share them with: validation names them as unknown fields
        return origin
    for side, own in sides.items():
        if not isinstance(own, dict):
            continue
        for key, value in shared.items():
            if isinstance(value, dict) and isinstance(own.get(key, {}), dict):
                mine = own.get(key, {})
                own[key] = {**value, **mine}
                origin.update({("sides", side, key, k): (key, k) for k in value if k not in mine})
            elif key not in own:
                own[key] = value
                origin[("sides", side, key)] = (key,)
    return origin


def load_hand_spec(path: str | Path, *, where: str | None = None, **provenance: Any) -> HandSpec:
    """Load and validate a hand manifest (TOML); URDF paths are resolved relative to its folder.

    Args:
        where: how errors name the file (default: its path).
        provenance: fields set on the spec (``plugin``, ``distribution``).

    Raises:
        SpecError: naming the file and each bad field, or a URDF mismatch.
    """
    p = Path(path)
    where = where or str(p)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise SpecError(where, f"cannot read hand spec ({err.strerror})") from err
    except tomllib.TOMLDecodeError as err:
        raise SpecError(where, f"not valid TOML ({err})") from err
    if "source_offsets" in data:
        raise SpecError(where, "source_offsets: is set by the registry from the sources' hand_offsets, "
                               "not by a hand manifest (a hand gives its own offsets in 'retarget')")
    shared = merge_shared_side_fields(data)
    data.setdefault("asset_dir", str(p.parent.resolve()))
    data["source_file"] = str(p)
    data.update(provenance)
    try:
        spec = HandSpec.model_validate(data)
    except ValidationError as err:
        raise SpecError(where, format_validation_error(err, shared)) from None
    problems = spec.check_assets()
    if problems:
        raise SpecError(where, problems)
    return spec


def load_hand_manifest(value: str, *, what: str = "", **provenance: Any) -> HandSpec:
    """Load the hand manifest an entry point of the ``unidex.manifests`` group names.

    Args:
        value: ``"package:file.toml"``, the file a resource of the (regular or namespace) package
            (:mod:`importlib.resources`; the package must be installed as files, not zipped).
        what: who names it, for errors (e.g. ``entry point 'x' of distribution d``).

    Raises:
        SpecError: naming the file, ``value``, ``what`` and each bad field.
    """
    from importlib import resources

    who = f"hand manifest '{value}'" + (f" ({what})" if what else "")
    package, sep, resource = value.partition(":")
    package, resource = package.strip(), resource.strip()
    if not sep or not package or not resource.endswith(".toml"):
        raise SpecError(who, f"value '{value}' is not of the form 'package:file.toml' (e.g. 'my_hands.foo:hand.toml')")
    try:
        root = resources.files(package)
    except ModuleNotFoundError as err:
        raise SpecError(who, f"package '{package}' of '{value}' cannot be imported ({err})") from None
    res = root
    for part in resource.split("/"):  # Traversable.joinpath takes one part on Python 3.10
        res = res / part
    if not isinstance(res, Path):
        raise SpecError(who, f"'{value}' is not a file on disk ({type(res).__name__}); install the "
                             "distribution unzipped (its URDFs are read as files)")
    if not res.is_file():
        found = sorted(f.name for f in root.iterdir() if f.name.endswith(".toml")) if root.is_dir() else []
        raise SpecError(who, f"package '{package}' has no file '{resource}' ({res}); TOML files there: "
                             f"{', '.join(found) or '(none)'}")
    return load_hand_spec(res, where=f"{res}, the {who}", **provenance)
