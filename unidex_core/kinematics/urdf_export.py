"""Export a hand's URDF, optionally hung from a ``dummy_base`` by a source's dummy-base offset.

The official UniDex code keeps one URDF per (dataset, hand, side) whose only difference is the origin
of one fixed joint from an empty root link to the hand. We store that offset as six numbers in the
hand's config (``sides.<side>.retarget.<source>``) and write the URDF in that form on request, for
tools that expect it (PyBullet IK, URDF viewers)::

    xml = export_urdf(spec, "right")                   # root = the hand's base link
    xml = export_urdf(spec, "right", source="hot3d")   # root = dummy_base -> dummy_base_joint -> base link

Pure: reads the hand's URDF, returns a string, writes nothing. Mesh filenames are made absolute so
the exported file loads from anywhere.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from typing import TYPE_CHECKING

from unidex_core.errors import SpecError, UnknownNameError

if TYPE_CHECKING:
    from unidex_core.specs import HandSpec

__all__ = ["DUMMY_BASE_LINK", "DUMMY_BASE_JOINT", "export_urdf", "source_choices"]

DUMMY_BASE_LINK = "dummy_base"
DUMMY_BASE_JOINT = "dummy_base_joint"


def _num(x: float) -> str:
    """Shortest text that parses back to the same float (so FK through the file is exact)."""
    return repr(float(x))


def source_choices(spec: HandSpec, side: str, known_sources: Iterable[str] = ()) -> list[str]:
    """Sources ``export_urdf`` accepts for this side: those with an offset for it (the hand's own or one a
    source contributes), plus ``known_sources``."""
    return sorted(set(spec.offset_sources(side)) | set(known_sources))


def export_urdf(spec: HandSpec, side: str, source: str | None = None, known_sources: Iterable[str] = ()) -> str:
    """The URDF of ``spec``'s ``side`` as an XML string.

    Args:
        source: ``None``: the hand's own URDF (root = the hand's base link). A source id: a
            ``dummy_base`` root link is prepended, joined to the base link by the fixed joint
            ``dummy_base_joint`` whose origin is ``spec.side(side).offset_for(source)``.
        known_sources: source ids valid even without an offset of their own (they get the
            ``default`` offset), e.g. the registered sources.

    Raises:
        UnknownNameError: ``source`` is neither declared by the hand nor in ``known_sources``.
        SpecError: the URDF cannot be read, or already has a ``dummy_base`` link/joint.
    """
    from unidex_core.kinematics.meshes import _resolve_mesh

    spec.side(side)  # raises UnknownNameError for a missing side
    path = spec.urdf_path(side)  # type: ignore[arg-type]
    info = spec.urdf_info(side)  # type: ignore[arg-type]  # validates the kinematic tree
    choices = source_choices(spec, side, known_sources)
    if source is not None and source not in choices:
        raise UnknownNameError("source", source, choices)
    try:
        robot = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise SpecError(str(path), f"cannot read URDF ({err})") from err

    # mesh files (if any) resolved to absolute paths
    for mesh in robot.iter("mesh"):
        fn = mesh.get("filename")
        if fn:
            mesh.set("filename", str(_resolve_mesh(fn, path.parent).resolve()))

    header = f" exported by unidex: hand '{spec.name}' side '{side}' from {path.name}"
    if source is not None:
        clash = [el.get("name") for el in robot if el.tag in ("link", "joint")
                 and el.get("name") in (DUMMY_BASE_LINK, DUMMY_BASE_JOINT)]
        if clash:
            raise SpecError(str(path), f"already has an element named {clash[0]!r}; cannot add the dummy base")
        origin = spec.offset_origin(side, source)
        off = origin.offset
        header += f"; dummy base offset of source '{source}' (" + (
            f"entry '{origin.entry}')" if origin.entry is not None else f"given by {origin.by})")
        link = ET.Element("link", name=DUMMY_BASE_LINK)
        joint = ET.Element("joint", name=DUMMY_BASE_JOINT, type="fixed")
        ET.SubElement(joint, "parent", link=DUMMY_BASE_LINK)
        ET.SubElement(joint, "child", link=info.root_link)
        ET.SubElement(joint, "origin", xyz=" ".join(map(_num, off.xyz)), rpy=" ".join(map(_num, off.rpy)))
        robot.insert(0, joint)
        robot.insert(0, link)
    robot.insert(0, ET.Comment(header + " "))
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
