"""Cheap, dependency-free reading of a URDF's kinematic facts (joints, limits, mimic, links).

This is what listings use (``unidex list-hands`` must stay fast and must not import torch);
the full model for kinematics lives in :mod:`unidex_core.kinematics`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from unidex_core.errors import SpecError

__all__ = ["JointInfo", "MimicInfo", "UrdfInfo", "read_urdf_info"]

MOVABLE_TYPES = ("revolute", "prismatic", "continuous")
SUPPORTED_TYPES = ("fixed",) + MOVABLE_TYPES


@dataclass(frozen=True)
class MimicInfo:
    """``q[joint] = multiplier * q[master] + offset`` (URDF ``<mimic>``)."""

    master: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class JointInfo:
    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    mimic: MimicInfo | None = None

    @property
    def movable(self) -> bool:
        return self.type in MOVABLE_TYPES


@dataclass(frozen=True)
class UrdfInfo:
    """Kinematic facts of one URDF file.

    Attributes:
        actuated_joints: every movable joint (mimic joints included), in file order.
        independent_joints: the movable joints that are not mimic slaves, in file order.
    """

    path: str
    robot_name: str
    root_link: str
    links: tuple[str, ...]
    joints: tuple[JointInfo, ...]
    actuated_joints: tuple[str, ...] = field(default=())
    independent_joints: tuple[str, ...] = field(default=())

    def joint(self, name: str) -> JointInfo:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    @property
    def mimic(self) -> dict[str, MimicInfo]:
        return {j.name: j.mimic for j in self.joints if j.mimic is not None}

    def limits(self) -> dict[str, tuple[float, float]]:
        """Lower and upper limit of every actuated joint (radians or metres)."""
        return {j.name: (j.lower, j.upper) for j in self.joints if j.movable}


def _floats(text: str | None, n: int, default: tuple[float, ...], where: str) -> tuple[float, ...]:
    if text is None:
        return default
    try:
        vals = tuple(float(v) for v in text.split())
    except ValueError as err:
        raise SpecError(where, f"expected {n} numbers, got '{text}'") from err
    if len(vals) != n:
        raise SpecError(where, f"expected {n} numbers, got {len(vals)} ('{text}')")
    return vals


def _vec3(text: str | None, default: tuple[float, float, float], where: str) -> tuple[float, float, float]:
    x, y, z = _floats(text, 3, default, where)
    return x, y, z


def parse_urdf_info(xml_text: str, path: str = "<string>") -> UrdfInfo:
    """Parse the kinematic facts of a URDF document. Raises :class:`SpecError` naming the element."""
    try:
        robot = ET.fromstring(xml_text)
    except ET.ParseError as err:
        raise SpecError(path, f"not valid XML ({err})") from err
    if robot.tag != "robot":
        raise SpecError(path, f"root element is <{robot.tag}>, expected <robot>")
    links = tuple(link.get("name", "") for link in robot.findall("link"))
    joints: list[JointInfo] = []
    children: set[str] = set()
    for el in robot.findall("joint"):
        name = el.get("name", "")
        where = f"{path}: joint '{name}'"
        jtype = el.get("type", "")
        if jtype not in SUPPORTED_TYPES:
            raise SpecError(where, f"type '{jtype}' is not supported; valid: {', '.join(SUPPORTED_TYPES)}")
        parent_el, child_el = el.find("parent"), el.find("child")
        if parent_el is None or child_el is None:
            raise SpecError(where, "needs <parent link=...> and <child link=...>")
        parent, child = parent_el.get("link", ""), child_el.get("link", "")
        for lk in (parent, child):
            if lk not in links:
                raise SpecError(where, f"refers to link '{lk}', which the URDF does not define")
        origin = el.find("origin")
        xyz = _vec3(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0), where + " origin xyz")
        rpy = _vec3(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0), where + " origin rpy")
        axis_el = el.find("axis")
        axis = _vec3(axis_el.get("xyz") if axis_el is not None else None, (1.0, 0.0, 0.0), where + " axis")
        lower, upper = -math.inf, math.inf
        limit = el.find("limit")
        if jtype in ("revolute", "prismatic"):
            lo_text = limit.get("lower") if limit is not None else None
            hi_text = limit.get("upper") if limit is not None else None
            if lo_text is None or hi_text is None:
                raise SpecError(where, f"a {jtype} joint needs <limit lower=... upper=...>")
            lower, upper = float(lo_text), float(hi_text)
            if not lower <= upper:
                raise SpecError(where, f"limit lower={lower} is above upper={upper}")
        mimic = None
        mimic_el = el.find("mimic")
        if mimic_el is not None:
            mimic = MimicInfo(
                master=mimic_el.get("joint", ""),
                multiplier=float(mimic_el.get("multiplier", "1")),
                offset=float(mimic_el.get("offset", "0")),
            )
        children.add(child)
        joints.append(JointInfo(name, jtype, parent, child, xyz, rpy, axis, lower, upper, mimic))
    roots = [lk for lk in links if lk not in children]
    if len(roots) != 1:
        raise SpecError(path, f"expected exactly one root link, found {len(roots)}: {roots}")
    names = {j.name for j in joints}
    for j in joints:
        if j.mimic is not None:
            if j.mimic.master not in names:
                raise SpecError(f"{path}: joint '{j.name}'", f"mimics unknown joint '{j.mimic.master}'")
            master = next(m for m in joints if m.name == j.mimic.master)
            if master.mimic is not None:
                raise SpecError(f"{path}: joint '{j.name}'", f"mimics '{master.name}', which is itself a mimic joint")
    actuated = tuple(j.name for j in joints if j.movable)
    independent = tuple(j.name for j in joints if j.movable and j.mimic is None)
    return UrdfInfo(path, robot.get("name", ""), roots[0], links, tuple(joints), actuated, independent)


@lru_cache(maxsize=64)
def read_urdf_info(path: str | Path) -> UrdfInfo:
    """Read (and cache) :class:`UrdfInfo` from a URDF file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise SpecError(str(p), f"cannot read URDF ({err.strerror})") from err
    return parse_urdf_info(text, str(p))
