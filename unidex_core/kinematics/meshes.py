"""Posed hand meshes and surface point samples (trimesh), from the ``<visual>`` geometry of a hand's URDF.

The unposed geometry of every link (primitives: ``box``, ``cylinder``, ``sphere``, ``capsule``; or a
``mesh`` file, resolved relative to the URDF) is read once per URDF file and cached, already moved by
its ``<visual><origin>`` into the link frame. Posing it is a rigid transform per link, so it is cheap
and batched::

    from unidex_core.kinematics.numpy_fk import link_poses_numpy
    poses = link_poses_numpy(spec.urdf_info("right"), {"index_mcp": q}, batch=B)   # link -> (B, 4, 4)
    verts, faces = posed_vertices(spec, "right", poses)                            # (B, V, 3), (F, 3)
    mesh = posed_mesh(spec, "right", poses, index=0)                               # trimesh.Trimesh
    pts = sample_surface(spec, "right", poses, n=2048, seed=0)                     # (B, 2048, 3)

Poses are ``T_base_link`` (the pose of each link in the hand's base frame, or in any frame you
like: the output is in the frame the poses are given in), numpy or torch (e.g. from
``load_hand_model(spec, side).link_poses(q)``; results are numpy). Heavy imports happen inside
functions.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from unidex_core.errors import InputError, SpecError
from unidex_core.geometry import transform_from_xyz_rpy
from unidex_core.urdf_info import _floats

if TYPE_CHECKING:
    import trimesh

    from unidex_core.specs import HandSpec

__all__ = [
    "LinkGeometry",
    "HandGeometry",
    "hand_geometry",
    "load_urdf_geometry",
    "posed_vertices",
    "posed_mesh",
    "sample_surface",
    "PRIMITIVES",
]

PRIMITIVES = ("box", "cylinder", "sphere", "capsule", "mesh")
_SECTIONS = 24  # facets around cylinders and capsules


@dataclass(frozen=True)
class LinkGeometry:
    """All visual geometry of one link, in the link frame: ``vertices (V, 3)``, ``faces (F, 3)``."""

    link: str
    vertices: np.ndarray
    faces: np.ndarray
    closed: bool = True
    """Closed with outward-facing triangles (consistent winding, positive volume): back faces can be culled."""

    @property
    def area(self) -> float:
        tri = self.vertices[self.faces]
        return float(0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())


@dataclass(frozen=True)
class HandGeometry:
    """The unposed geometry of one URDF: the links that have visuals, in URDF order.

    Attributes:
        urdf: the URDF file.
        links: per link with geometry, a :class:`LinkGeometry` (link frame).
        vertices: ``(V, 3)`` all links' vertices, each in its own link frame (concatenated).
        faces: ``(F, 3)`` indices into ``vertices``.
        vertex_link: ``(V,)`` index into ``links`` of each vertex.
        face_link: ``(F,)`` index into ``links`` of each face.
        face_area: ``(F,)`` triangle areas (m^2; invariant under posing).
        face_closed: ``(F,)`` the face belongs to a closed, outward-wound link mesh.
    """

    urdf: str
    links: tuple[LinkGeometry, ...]
    vertices: np.ndarray
    faces: np.ndarray
    vertex_link: np.ndarray
    face_link: np.ndarray
    face_area: np.ndarray
    face_closed: np.ndarray

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(g.link for g in self.links)


def _primitive(geom: ET.Element, urdf_dir: Path, where: str) -> Any:
    """One ``<geometry>`` element -> ``trimesh.Trimesh`` centred as the URDF defines it."""
    import trimesh

    shapes = [c for c in geom if c.tag in PRIMITIVES]
    if len(shapes) != 1:
        found = [c.tag for c in geom]
        raise SpecError(where, f"<geometry> needs exactly one of {', '.join(PRIMITIVES)}; found {found}")
    el = shapes[0]

    def num(attr: str) -> float:
        v = el.get(attr)
        if v is None:
            raise SpecError(where, f"<{el.tag}> needs the attribute '{attr}'")
        try:
            x = float(v)
        except ValueError as err:
            raise SpecError(where, f"<{el.tag} {attr}='{v}'> is not a number") from err
        if not (x > 0 and np.isfinite(x)):
            raise SpecError(where, f"<{el.tag} {attr}='{v}'> must be a positive number")
        return x

    if el.tag == "box":
        size = _floats(el.get("size"), 3, (), where + " <box size>")
        if min(size) <= 0:
            raise SpecError(where, f"<box size='{el.get('size')}'> must be three positive numbers")
        return trimesh.creation.box(extents=size)
    if el.tag == "cylinder":
        return trimesh.creation.cylinder(radius=num("radius"), height=num("length"), sections=_SECTIONS)
    if el.tag == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=num("radius"))
    if el.tag == "capsule":  # not URDF 1.0, but common (length = the cylinder part, as in SDF)
        return trimesh.creation.capsule(height=num("length"), radius=num("radius"), count=[_SECTIONS, _SECTIONS // 2])
    # mesh file
    fn = el.get("filename")
    if not fn:
        raise SpecError(where, "<mesh> needs a 'filename'")
    path = _resolve_mesh(fn, urdf_dir)
    if not path.is_file():
        raise SpecError(where, f"mesh file '{fn}' not found (looked for {path})")
    mesh = trimesh.load(str(path), force="mesh", process=False)
    scale = _floats(el.get("scale"), 3, (1.0, 1.0, 1.0), where + " <mesh scale>")
    mesh.apply_scale(np.asarray(scale))
    return mesh


def _resolve_mesh(filename: str, urdf_dir: Path) -> Path:
    """A ``<mesh filename>`` as a path: absolute, ``file://``, or relative to the URDF's folder.

    ``package://pkg/rest`` is looked up as ``rest`` relative to the URDF folder (no ROS here).
    """
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    elif filename.startswith("package://"):
        filename = filename[len("package://"):].partition("/")[2]
    p = Path(filename)
    return p if p.is_absolute() else (urdf_dir / p)


def load_urdf_geometry(urdf: str | Path) -> HandGeometry:
    """Read (and cache, per file and modification time) the visual geometry of a URDF file.

    Raises:
        SpecError: naming the file, link and element at fault.
    """
    p = Path(urdf).resolve()
    try:
        mtime = os.stat(p).st_mtime_ns
    except OSError as err:
        raise SpecError(str(p), f"cannot read URDF ({err.strerror})") from err
    return _load_geometry(str(p), mtime)


@lru_cache(maxsize=64)
def _load_geometry(path: str, mtime: int) -> HandGeometry:
    import trimesh

    try:
        robot = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise SpecError(path, f"not valid XML ({err})") from err
    urdf_dir = Path(path).parent
    links: list[LinkGeometry] = []
    for link in robot.findall("link"):
        name = link.get("name", "")
        parts = []
        for k, vis in enumerate(link.findall("visual")):
            where = f"{path}: link '{name}' visual {k}"
            geom = vis.find("geometry")
            if geom is None:
                raise SpecError(where, "<visual> without <geometry>")
            mesh = _primitive(geom, urdf_dir, where)
            origin = vis.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3, (0.0, 0.0, 0.0), where + " origin xyz")
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3, (0.0, 0.0, 0.0), where + " origin rpy")
            mesh.apply_transform(transform_from_xyz_rpy(xyz, rpy))
            parts.append(mesh)
        if parts:
            closed = all(bool(m.is_watertight and m.is_winding_consistent and m.volume > 0) for m in parts)
            # trimesh annotates concatenate as returning any Geometry; of meshes it is a Trimesh
            m = cast("trimesh.Trimesh", trimesh.util.concatenate(parts)) if len(parts) > 1 else parts[0]
            links.append(LinkGeometry(name, np.asarray(m.vertices, dtype=np.float64),
                                      np.asarray(m.faces, dtype=np.int64), closed))
    if not links:  # a kinematics-only URDF: empty geometry (pictures fall back to a stick figure)
        e3, ei = np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        return HandGeometry(path, (), e3, ei.reshape(0, 3), ei, ei, np.zeros(0), np.zeros(0, dtype=bool))
    nv = np.cumsum([0] + [len(g.vertices) for g in links])
    vertices = np.concatenate([g.vertices for g in links])
    faces = np.concatenate([g.faces + nv[i] for i, g in enumerate(links)])
    vertex_link = np.repeat(np.arange(len(links)), [len(g.vertices) for g in links])
    face_link = np.repeat(np.arange(len(links)), [len(g.faces) for g in links])
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    face_closed = np.array([g.closed for g in links])[face_link]
    for arr in (vertices, faces, vertex_link, face_link, area, face_closed):
        arr.setflags(write=False)
    return HandGeometry(path, tuple(links), vertices, faces, vertex_link, face_link, area, face_closed)


def hand_geometry(spec: HandSpec, side: str) -> HandGeometry:
    """The cached unposed geometry of ``spec``'s ``side``."""
    return load_urdf_geometry(spec.urdf_path(side))  # type: ignore[arg-type]


def _require_geometry(spec: HandSpec, side: str) -> HandGeometry:
    geo = hand_geometry(spec, side)
    if not geo.links:
        raise SpecError(geo.urdf, "no link has <visual> geometry; there is no surface to mesh or sample")
    return geo


def _as_numpy(T: Any) -> np.ndarray:
    """numpy or torch (any device, with or without grad) -> float64 numpy."""
    if hasattr(T, "detach"):
        T = T.detach().cpu().numpy()
    return np.asarray(T, dtype=np.float64)


def _stack_poses(geo: HandGeometry, link_poses: Mapping[str, Any], what: str) -> tuple[np.ndarray, bool]:
    """``link -> (B,4,4) | (4,4)`` -> ``(B, L, 4, 4)`` for the links with geometry; and whether batched."""
    missing = [n for n in geo.link_names if n not in link_poses]
    if missing:
        raise InputError(f"{what}: link_poses lacks link(s) {missing} (has {sorted(link_poses)[:8]}...)")
    mats = [_as_numpy(link_poses[n]) for n in geo.link_names]
    if not mats:  # no geometry: only the batch shape matters
        any_pose = _as_numpy(next(iter(link_poses.values()), np.eye(4)))
        batched = any_pose.ndim == 3
        return np.zeros((any_pose.shape[0] if batched else 1, 0, 4, 4)), batched
    shapes = {m.shape for m in mats}
    if len(shapes) != 1:
        raise InputError(f"{what}: link poses have different shapes {sorted(shapes)}")
    shape = shapes.pop()
    if shape == (4, 4):
        return np.stack(mats)[None], False
    if len(shape) != 3 or shape[1:] != (4, 4):
        raise InputError(f"{what}: link poses must be (4, 4) or (B, 4, 4), got {shape}")
    return np.stack(mats, axis=1), True


def _pose_points(geo: HandGeometry, T: np.ndarray, points: np.ndarray, link_idx: np.ndarray) -> np.ndarray:
    """Points ``(P, 3)`` in their links' frames (``link_idx (P,)``) -> ``(B, P, 3)`` with ``T (B, L, 4, 4)``."""
    out = np.empty((T.shape[0], len(points), 3))
    for i in range(len(geo.links)):
        sel = link_idx == i
        R, t = T[:, i, :3, :3], T[:, i, :3, 3]
        out[:, sel] = np.einsum("bij,pj->bpi", R, points[sel]) + t[:, None, :]
    return out


def posed_vertices(spec: HandSpec, side: str, link_poses: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of the posed hand and the (shared) faces.

    Args:
        link_poses: ``T_base_link`` per link, ``(B, 4, 4)`` or ``(4, 4)`` (e.g. from
            :func:`~unidex_core.kinematics.numpy_fk.link_poses_numpy`); every link with geometry is needed.

    Returns:
        ``vertices`` ``(B, V, 3)`` (or ``(V, 3)`` for unbatched poses) and ``faces`` ``(F, 3)``.
    """
    geo = hand_geometry(spec, side)
    T, batched = _stack_poses(geo, link_poses, f"hand '{spec.name}' side '{side}'")
    v = _pose_points(geo, T, geo.vertices, geo.vertex_link)
    return (v if batched else v[0]), np.array(geo.faces)


def posed_mesh(spec: HandSpec, side: str, link_poses: Mapping[str, Any], index: int = 0) -> trimesh.Trimesh:
    """The whole hand as one ``trimesh.Trimesh`` posed by ``link_poses`` (batch element ``index``).

    ``mesh.metadata["face_link"]`` ``(F,)`` names each face's link (index into ``metadata["links"]``).
    """
    import trimesh

    _require_geometry(spec, side)
    verts, faces = posed_vertices(spec, side, link_poses)
    if verts.ndim == 3:
        if not -verts.shape[0] <= index < verts.shape[0]:
            raise InputError(f"index {index} is outside the batch of {verts.shape[0]} poses")
        verts = verts[index]
    geo = hand_geometry(spec, side)
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False)
    mesh.metadata.update(links=list(geo.link_names), face_link=np.array(geo.face_link), hand=spec.name, side=side)
    return mesh


@lru_cache(maxsize=32)
def _body_samples(path: str, mtime: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-weighted points on the unposed geometry (each in its link frame) and their link indices."""
    geo = _load_geometry(path, mtime)
    rng = np.random.default_rng(seed)
    p = geo.face_area / geo.face_area.sum()
    face = rng.choice(len(p), size=n, p=p)
    r1, r2 = rng.random(n), rng.random(n)
    flip = r1 + r2 > 1.0  # fold the unit square onto the triangle: uniform barycentrics
    r1[flip], r2[flip] = 1.0 - r1[flip], 1.0 - r2[flip]
    tri = geo.vertices[geo.faces[face]]
    pts = tri[:, 0] + r1[:, None] * (tri[:, 1] - tri[:, 0]) + r2[:, None] * (tri[:, 2] - tri[:, 0])
    link = geo.face_link[face]
    pts.setflags(write=False)
    link.setflags(write=False)
    return pts, link


def sample_surface(spec: HandSpec, side: str, link_poses: Mapping[str, Any], n: int, seed: int = 0,
                   return_links: bool = False):
    """``n`` points on the posed hand's surface, uniform by area, deterministic in ``seed``.

    The points are drawn once on the unposed links and carried along by the link poses, so the
    same ``(n, seed)`` gives the same body points for every configuration (point ``i`` of frame ``t``
    and of frame ``t+1`` are the same spot on the hand).

    Args:
        link_poses: ``T_base_link`` per link, ``(B, 4, 4)`` or ``(4, 4)``.
        return_links: also return, per point, the index ``(n,)`` of its link in
            ``hand_geometry(spec, side).link_names``.

    Returns:
        ``(n, 3)`` for ``(4, 4)`` poses, ``(B, n, 3)`` for ``(B, 4, 4)`` poses (and the link indices).

    Raises:
        SpecError: the URDF has no visual geometry. InputError: bad ``n`` or poses.
    """
    if isinstance(n, bool) or int(n) != n or n < 0:
        raise InputError(f"n must be a non-negative integer, got {n!r}")
    geo = _require_geometry(spec, side)
    T, batched = _stack_poses(geo, link_poses, f"hand '{spec.name}' side '{side}'")
    pts, link = _body_samples(geo.urdf, os.stat(geo.urdf).st_mtime_ns, int(n), int(seed))
    out = _pose_points(geo, T, pts, link)
    out = out if batched else out[0]
    return (out, np.array(link)) if return_links else out
