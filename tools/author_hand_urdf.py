#!/usr/bin/env python
"""How the first-party hand URDFs were authored: re-write a reference URDF in the project's own form.

The eight hands' ``unidex_hands/<name>/{right,left}.urdf`` were produced by this script from the kinematic
figures of the UniDex reference release (``unidex-ai/UniDex@97d869e``, ``HandAdapter/urdf/base/<Hand>/<side>/
main.urdf``). What is carried over and what is not:

* kept exactly (the same text of every figure): every link and joint name, joint type, parent/child,
  ``<origin xyz rpy>``, ``<axis>``, ``<limit>`` and ``<mimic>`` -- so commands map 1:1 onto the vendors' drivers;
* dropped: the reference's empty root link and the fixed joint hanging the hand from it (``base_joint`` /
  ``base_to_palm`` / ``world_joint``). Its origin is the per-source dummy-base offset, which each hand stores
  as a few numbers in ``hand.toml`` (``retarget``); our root link is the hand's base link;
* dropped: inertials, collision shapes, meshes, ``<dynamics>``;
* new: simple visual geometry of our own, enough for rendering and point clouds: a cylinder (with a
  rounded end) from each link's origin to each of its child joints; for palm-like links (three or more
  children) a box over the joint origins with its edges along the reference root frame's axes (the canonical
  wrist axes: X into the palm, Z along the fingers); a sphere at knuckles whose child joint sits at the origin.

Runtime code never reads the reference; the generated files are committed. Usage::

    python tools/author_hand_urdf.py REF.urdf OUT.urdf --name inspire_right
    python tools/author_hand_urdf.py --all REF_ROOT   # REF_ROOT = .../unidex-official/urdf; writes unidex_hands/*
    python tools/author_hand_urdf.py --retarget REF_ROOT Inspire right   # prints the hand.toml retarget table
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from unidex_core.geometry import rpy_from_rotation  # noqa: E402
from unidex_core.kinematics.numpy_fk import link_poses_numpy  # noqa: E402
from unidex_core.urdf_info import parse_urdf_info  # noqa: E402

HANDS = ("Ability", "Allegro", "Inspire", "Leap", "Oymotion", "Shadow", "Wuji", "Xhand")
# reference folder of each dataset calibration -> our source id
SOURCES = {"base": "default", "H2o": "h2o", "HOI4D": "hoi4d", "Taco": "taco", "hot3d": "hot3d"}
UPSTREAM = "unidex-ai/UniDex@97d869e"
MIN_SEGMENT = 0.002  # m: child joints closer than this to a link's origin get no segment


def _num(v: float) -> str:
    s = f"{v:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _vec(v) -> str:
    return " ".join(_num(float(x)) for x in v)


def _floats(text: str | None, default=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.array([float(x) for x in text.split()]) if text else np.array(default, float)


def _link_of(joint: ET.Element, which: str) -> str:
    """The ``link`` of a joint's ``<parent>`` or ``<child>``."""
    el = joint.find(which)
    link = el.get("link") if el is not None else None
    if link is None:
        raise SystemExit(f"joint '{joint.get('name')}': no <{which} link=...>")
    return link


def _figure(text: str) -> str:
    """The reference figure string with whitespace normalised (numbers stay as written)."""
    return " ".join(text.split())


class Reference:
    """The kinematic skeleton of a reference URDF (links and joints in file order)."""

    def __init__(self, path: Path):
        self.path = path
        self.tree = ET.parse(path)
        robot = self.tree.getroot()
        self.items = [el for el in robot if el.tag in ("link", "joint")]
        self.joints = [el for el in self.items if el.tag == "joint"]
        children = {_link_of(j, "child") for j in self.joints}
        roots = [el.get("name") for el in self.items if el.tag == "link" and el.get("name") not in children]
        if len(roots) != 1:
            raise SystemExit(f"{path}: expected one root link, found {roots}")
        self.root = roots[0]
        root_joints = [j for j in self.joints if _link_of(j, "parent") == self.root]
        if len(root_joints) != 1 or root_joints[0].get("type") != "fixed":
            raise SystemExit(f"{path}: the root link '{self.root}' must have exactly one fixed child joint")
        self.root_joint = root_joints[0]
        self.base = _link_of(self.root_joint, "child")

    def root_offset(self) -> tuple[np.ndarray, np.ndarray]:
        o = self.root_joint.find("origin")
        return _floats(o.get("xyz") if o is not None else None), _floats(o.get("rpy") if o is not None else None)


def _children(joints) -> dict[str, list[tuple[str, np.ndarray, bool]]]:
    out: dict[str, list] = {}
    for j in joints:
        o = j.find("origin")
        xyz = _floats(o.get("xyz") if o is not None else None)
        child, movable = _link_of(j, "child"), j.get("type") != "fixed"
        out.setdefault(_link_of(j, "parent"), []).append((child, xyz, movable))
    return out


def _rigid_to_root(base: str, joints) -> set[str]:
    """Links attached to ``base`` through fixed joints only."""
    rigid, frontier = {base}, [base]
    while frontier:
        p = frontier.pop()
        for j in joints:
            if _link_of(j, "parent") == p and j.get("type") == "fixed":
                c = _link_of(j, "child")
                rigid.add(c)
                frontier.append(c)
    return rigid


def _finger_radius(kids: dict, palms: list[str]) -> float:
    """Finger radius from the spacing of the finger bases on the palm (40 %, within 6..13 mm)."""
    gaps = []
    for palm in palms:
        pts = np.array([p for _, p, movable in kids[palm] if movable and np.linalg.norm(p) > MIN_SEGMENT])
        if len(pts) >= 2:
            d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e9
            gaps += list(d.min(axis=1))
    gap = float(np.median(gaps)) if gaps else 0.02
    return float(np.clip(0.4 * gap, 0.006, 0.013))


def _frame_along(d: np.ndarray) -> np.ndarray:
    """A rotation whose Z axis is the unit vector ``d``."""
    z = d / np.linalg.norm(d)
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _visual(origin_xyz, R, geometry: str, material: str) -> str:
    return (f'    <visual><origin xyz="{_vec(origin_xyz)}" rpy="{_vec(rpy_from_rotation(R))}"/>'
            f"<geometry>{geometry}</geometry><material name=\"{material}\"/></visual>")


def _palm_box(points: np.ndarray, r: float, R_frame_link: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Box around ``points`` ``(N, 3)`` (link frame) padded by ``r``, its edges along the axes of a frame.

    ``R_frame_link`` is the link's rotation in that frame (the reference's dummy base, whose axes are the
    canonical wrist axes: X into the palm, Z along the fingers). Returns (centre, R_link_box, size).
    """
    local = points @ R_frame_link.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    return R_frame_link.T @ ((lo + hi) / 2), R_frame_link.T, np.maximum(hi - lo + 2 * r, 2.5 * r)


def link_visuals(name: str, kids: dict, rigid: set[str], palms: set[str], r: float, R_frame: dict) -> list[str]:
    out = []
    ch = kids.get(name, [])
    far = [(c, p) for c, p, _ in ch if np.linalg.norm(p) > MIN_SEGMENT]
    if name in palms:
        pts = np.array([np.zeros(3)] + [p for _, p in far])
        c, R, size = _palm_box(pts, r, R_frame[name])
        out.append(_visual(c, R, f'<box size="{_vec(size)}"/>', "unidex_palm"))
        return out
    radius = 1.6 * r if name in rigid else r
    material = "unidex_palm" if name in rigid else "unidex_finger"
    for child, p in far:
        L = float(np.linalg.norm(p))
        out.append(_visual(p / 2, _frame_along(p), f'<cylinder radius="{_num(radius)}" length="{_num(L)}"/>', material))
        if not kids.get(child):  # a leaf (fingertip): round the end
            out.append(_visual(p, np.eye(3), f'<sphere radius="{_num(radius)}"/>', material))
    if ch and not far:  # a knuckle: the child joint sits at this link's origin
        out.append(_visual(np.zeros(3), np.eye(3), f'<sphere radius="{_num(1.1 * radius)}"/>', material))
    return out


def author(ref_path: Path, robot_name: str, source_label: str) -> str:
    ref = Reference(ref_path)
    joints = [j for j in ref.joints if j is not ref.root_joint]
    kids = _children(joints)
    rigid = _rigid_to_root(ref.base, joints)
    palms = {lk for lk, ch in kids.items() if sum(np.linalg.norm(p) > MIN_SEGMENT for _, p, _ in ch) >= 3}
    r = _finger_radius(kids, sorted(palms))
    # link orientations in the reference's root frame at the zero configuration (palm boxes follow its axes)
    poses = link_poses_numpy(parse_urdf_info(ref_path.read_text(encoding="utf-8"), str(ref_path)), {}, 1)
    R_frame = {lk: T[0, :3, :3] for lk, T in poses.items()}
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- {robot_name}: authored by tools/author_hand_urdf.py for the UniDex project. Kinematics (link and",
        f"     joint names, origins, axes, limits, mimic) carried over unchanged from {UPSTREAM}",
        f"     {source_label}; the reference root link and its fixed joint are dropped (the",
        "     dummy-base offset lives in hand.toml). Visual geometry: the project's own primitives.",
        "     Generated file: edit the generator, not this file. -->",
        f'<robot name="{robot_name}">',
        '  <material name="unidex_palm"><color rgba="0.42 0.45 0.50 1"/></material>',
        '  <material name="unidex_finger"><color rgba="0.78 0.80 0.83 1"/></material>',
    ]
    for el in ref.items:
        name = el.get("name")
        if name is None:
            raise SystemExit(f"{ref_path}: a <{el.tag}> without a name")
        if el.tag == "link":
            if name == ref.root:
                continue
            vis = link_visuals(name, kids, rigid, palms, r, R_frame)
            lines += [f'  <link name="{name}">', *vis, "  </link>"] if vis else [f'  <link name="{name}"/>']
            continue
        if el is ref.root_joint:
            continue
        parts = [f'  <joint name="{name}" type="{el.get("type")}">',
                 f'    <parent link="{_link_of(el, "parent")}"/>',
                 f'    <child link="{_link_of(el, "child")}"/>']
        o = el.find("origin")
        if o is not None:
            attrs = " ".join(f'{k}="{_figure(v)}"' for k in ("xyz", "rpy") if (v := o.get(k)) is not None)
            parts.append(f"    <origin {attrs}/>")
        a = el.find("axis")
        if a is not None and el.get("type") != "fixed":
            parts.append(f'    <axis xyz="{_figure(a.get("xyz", "1 0 0"))}"/>')
        lim = el.find("limit")
        if lim is not None and el.get("type") != "fixed":
            attrs = " ".join(f'{k}="{_figure(v)}"' for k in ("lower", "upper", "effort", "velocity")
                             if (v := lim.get(k)) is not None)
            parts.append(f"    <limit {attrs}/>")
        m = el.find("mimic")
        if m is not None:
            attrs = " ".join(f'{k}="{_figure(v)}"' for k in ("joint", "multiplier", "offset")
                             if (v := m.get(k)) is not None)
            parts.append(f"    <mimic {attrs}/>")
        lines += parts + ["  </joint>"]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _toml_list(v) -> str:
    return ", ".join(repr(float(x) + 0.0) for x in v)  # + 0.0 turns -0.0 into 0.0


def retarget_table(ref_root: Path, hand: str, side: str) -> str:
    """The hand.toml ``[sides.<side>.retarget]`` table: each dataset's root-joint origin."""
    rows = [f"[sides.{side}.retarget]"]
    for folder, source in SOURCES.items():
        p = ref_root / folder / hand / side / "main.urdf"
        xyz, rpy = Reference(p).root_offset()
        rows.append(f"{source} = {{ xyz = [{_toml_list(xyz)}], rpy = [{_toml_list(rpy)}] }}")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("paths", nargs="*")
    ap.add_argument("--name", help="robot name of the written URDF")
    ap.add_argument("--all", action="store_true", help="author all eight hands, both sides, from REF_ROOT")
    ap.add_argument("--retarget", action="store_true", help="print the retarget table of HAND SIDE")
    args = ap.parse_args(argv)
    if args.retarget:
        ref_root, hand, side = Path(args.paths[0]), args.paths[1], args.paths[2]
        print(retarget_table(ref_root, hand, side))
        return 0
    if args.all:
        ref_root = Path(args.paths[0])
        for hand in HANDS:
            for side in ("right", "left"):
                src = ref_root / "base" / hand / side / "main.urdf"
                out = REPO / "unidex_hands" / hand.lower() / f"{side}.urdf"
                out.parent.mkdir(parents=True, exist_ok=True)
                label = f"HandAdapter/urdf/base/{hand}/{side}/main.urdf"
                out.write_text(author(src, f"{hand.lower()}_{side}", label), encoding="utf-8")
                print(f"wrote {out.relative_to(REPO)}")
        return 0
    if len(args.paths) != 2:
        ap.error("give REF.urdf OUT.urdf, or --all REF_ROOT, or --retarget REF_ROOT HAND SIDE")
    src, out = Path(args.paths[0]), Path(args.paths[1])
    Path(out).write_text(author(src, args.name or out.stem, str(src)), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
