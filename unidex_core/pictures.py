"""Pictures of hands (``unidex show-hand NAME --image out.png``): matplotlib, Agg backend, no display.

For each side, the hand is drawn open (every FAAS slot at 0, within the joint limits) and
half-closed (every independent joint at the middle of its range; mimic joints follow their masters),
seen from the palm side with the fingers pointing up. Links are coloured by finger, fingertips are
marked and named, every actuated joint carries its FAAS slot number (grey boxes: mimic joints), the
canonical wrist frame is drawn as an X/Y/Z triad, and a key lists slot -> joint.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import frame_from_directions
from unidex_core.raster import rasterize

if TYPE_CHECKING:
    from unidex_core.specs import HandSpec

__all__ = ["hand_picture", "preview_configurations", "FINGER_COLOURS"]

_VIEW_OPEN = (0.35, 0.15)  # (azimuth towards the thumb, elevation towards the fingertips), radians
_VIEW_HALF = (0.6, -0.5)

FINGER_COLOURS = {
    "thumb": "#d95f5f",
    "index": "#e89a3c",
    "middle": "#5fa65a",
    "ring": "#4f86c6",
    "little": "#9467bd",
    "palm": "#b8b8b8",
}


def preview_configurations(spec: HandSpec, side: str) -> tuple[np.ndarray, np.ndarray]:
    """The ``open`` and ``half-closed`` joint vectors ``(n_actuated,)`` (URDF order) drawn in the picture.

    Open: every FAAS slot at 0 (flexion 0 = open, the same pose on every hand and side), i.e. each
    independent joint at ``-offset / scale``; half-closed: each independent joint at the middle of its
    range. Both are clipped to the range that keeps every mimic slave within its own limits, and the
    mimic joints follow their masters.
    """
    from unidex_core.faas import SLOTS_PER_HAND, faas_map
    from unidex_core.kinematics.mimic import MimicMap

    info = spec.urdf_info(side)  # type: ignore[arg-type]
    mm = MimicMap.from_urdf_info(info)
    lo, hi = mm.independent_limits(info)
    q_zero = faas_map(spec, side).decode_joints(np.zeros(SLOTS_PER_HAND), enforce_mimic=False)
    return mm.expand(np.clip(mm.reduce(q_zero), lo, hi)), mm.expand((lo + hi) / 2.0)


@dataclass
class _View:
    """Orthographic camera: rows of ``R`` are screen right, screen up, toward the viewer (hand base frame)."""

    R: np.ndarray
    centre: np.ndarray

    def project(self, p: np.ndarray) -> np.ndarray:
        """``(..., 3)`` -> ``(..., 3)`` = screen x, screen y, depth (larger = nearer)."""
        return (np.asarray(p) - self.centre) @ self.R.T


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v * 0.0


def _palm_view(R_canon: np.ndarray, wrist: np.ndarray, tips_open: np.ndarray, tips_half: np.ndarray,
               azimuth: float = 0.5, elevation: float = -0.25) -> np.ndarray:
    """Rows (right, up, toward viewer) of a view from the palm side, fingers up, slightly oblique.

    ``up`` points from the wrist to the open fingertips; the viewer sits on the side the fingertips
    move to when the hand closes (the palm side). The canonical frame breaks ties.
    """
    up = _unit(tips_open.mean(0) - wrist)
    if not np.any(up):
        up = R_canon[:, 2]
    close = tips_half.mean(0) - tips_open.mean(0)
    if np.linalg.norm(close - (close @ up) * up) < 1e-4:  # nothing closes: use canonical X (into the palm)
        close = R_canon[:, 0]
    # palm: Z up, X the palm side (close made orthogonal to up), Y = Z x X
    palm = frame_from_directions(np.zeros(3), up, close, axes="zx")[:3, :3]
    n, right = palm[:, 0], palm[:, 1]
    toward = np.cos(elevation) * (np.cos(azimuth) * n + np.sin(azimuth) * right) + np.sin(elevation) * up
    # the view: Z toward the viewer, Y (screen up) on up's side, X = Y x Z (screen right)
    return frame_from_directions(np.zeros(3), toward, up, axes="zy")[:3, :3].T


def _finger_of_links(info, fingers: Iterable[str], tips: Iterable[str]) -> dict[str, str]:
    """Link -> finger name for the links on exactly one fingertip's chain; others -> ``palm``."""
    parent = {j.child: j.parent for j in info.joints}
    owners: dict[str, set[str]] = {}
    for finger, tip in zip(fingers, tips, strict=True):
        lk: str | None = tip
        while lk is not None:
            owners.setdefault(lk, set()).add(finger)
            lk = parent.get(lk)
    return {lk: (next(iter(o)) if len(o) == 1 else "palm") for lk, o in owners.items()}


def _common_ancestor(info, links: list[str]) -> str:
    """The deepest link that is an ancestor of (or equal to) every link in ``links``."""
    parent = {j.child: j.parent for j in info.joints}

    def chain(lk: str) -> list[str]:
        out = [lk]
        while out[-1] in parent:
            out.append(parent[out[-1]])
        return out[::-1]  # root first

    chains = [chain(lk) for lk in links]
    common = info.root_link
    for level in zip(*chains, strict=False):  # the chains' common prefix: it ends with the shortest chain
        if len(set(level)) != 1:
            break
        common = level[0]
    return common


def _descendants(info, link: str) -> set[str]:
    """``link`` and every link below it in the kinematic tree."""
    out, stack = {link}, [link]
    while stack:
        lk = stack.pop()
        for j in info.joints:
            if j.parent == lk and j.child not in out:
                out.add(j.child)
                stack.append(j.child)
    return out


def _spread_labels(start: np.ndarray, size: np.ndarray, obstacles: np.ndarray | None = None,
                   iters: int = 200) -> np.ndarray:
    """Move label boxes (centres ``(K, 2)``, width/height ``(K, 2)``) until they do not overlap.

    Overlapping pairs are pushed apart along the axis of least overlap; ``obstacles`` ``(M, 2)`` are
    points (the marked joints and tips) no box may cover. Labels drift back towards ``start``.
    """
    pos = start.astype(float).copy()
    k = len(pos)
    obstacles = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, float)
    tie = np.sign(np.arange(k)[:, None] - np.arange(k)[None, :]).astype(float)  # break exact ties

    def push(d: np.ndarray, overlap: np.ndarray, hit: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        axis = np.argmin(overlap, axis=-1)[..., None]  # the axis that needs the least motion
        amount = np.take_along_axis(overlap, axis, -1)[..., 0]
        sgn = np.take_along_axis(np.sign(d), axis, -1)[..., 0]
        sgn = np.where(sgn == 0, fallback, sgn)
        step = np.zeros(d.shape)
        np.put_along_axis(step, axis, (hit * sgn * amount)[..., None], -1)
        return step.sum(1)

    for _ in range(iters):
        d = pos[:, None, :] - pos[None, :, :]
        overlap = (size[:, None, :] + size[None, :, :]) / 2 - np.abs(d)
        hit = (overlap > 0).all(-1) & ~np.eye(k, dtype=bool)
        move = 0.5 * push(d, overlap, hit, tie)
        if len(obstacles):
            d = pos[:, None, :] - obstacles[None, :, :]
            overlap = size[:, None, :] / 2 * 1.15 - np.abs(d)
            move += push(d, overlap, (overlap > 0).all(-1), np.ones(d.shape[:2]))
        if not move.any():
            break
        pos += move + 0.02 * (start - pos)
    return pos


def _label_box(text: str, fontsize: float, pt: float) -> np.ndarray:
    """Approximate width and height (data units) of a boxed label; ``pt`` = data units per point."""
    return np.array([0.62 * fontsize * len(text) + 5.0, 1.25 * fontsize + 4.0]) * pt


def _zbuffer(tri: np.ndarray, keep: np.ndarray, n: int) -> np.ndarray:
    """Rasterise triangles ``(F, 3, 3)`` (pixel x, pixel y, depth; larger depth = nearer) into an
    ``n x n`` image; returns the index of the visible face per pixel ``(n, n)`` (-1: background).

    Row ``i`` is pixel-centre y = ``i + 0.5``. Only faces with ``keep`` are drawn. The depth is
    affine in screen space (an orthographic view), so it is the key :func:`unidex_core.raster.rasterize`
    keeps the largest of per pixel.
    """
    drawn = np.flatnonzero(keep)
    if not len(drawn):
        return np.full((n, n), -1, dtype=np.int64)
    t = tri[drawn]
    _, face = rasterize(t[..., 0] - 0.5, t[..., 1] - 0.5, t[..., 2], (n, n), with_faces=True)
    assert face is not None
    return np.where(face >= 0, drawn[np.maximum(face, 0)], -1)


def _shaded_image(tri: np.ndarray, keep: np.ndarray, colour: np.ndarray, face_link: np.ndarray, half: float,
                  pixels: int, supersample: int = 2) -> np.ndarray:
    """RGBA image ``(pixels, pixels, 4)`` of triangles in data units ``[-half, half]^2``, transparent background.

    Rendered at ``supersample`` times the resolution and averaged down (anti-aliasing); pixels where
    the visible link changes get a dark outline.
    """
    n = pixels * supersample
    px = (tri[..., :2] + half) * (n / (2 * half))
    face = _zbuffer(np.concatenate([px, tri[..., 2:]], axis=-1), keep, n)
    hit = face >= 0
    link = np.where(hit, face_link[np.maximum(face, 0)], -1)
    rgba = np.zeros((n, n, 4))
    rgba[hit, :3] = colour[face[hit]]
    rgba[hit, 3] = 1.0
    edge = np.zeros((n, n), dtype=bool)
    for axis in (0, 1):
        d = np.diff(link, axis=axis) != 0
        pad = [(0, 0), (0, 0)]
        pad[axis] = (0, 1)
        edge |= np.pad(d, pad)
        pad[axis] = (1, 0)
        edge |= np.pad(d, pad)
    edge &= hit
    rgba[edge, :3] *= 0.35
    # average down: premultiplied alpha keeps edges against the background clean
    rgba[..., :3] *= rgba[..., 3:]
    small = rgba.reshape(pixels, supersample, pixels, supersample, 4).mean(axis=(1, 3))
    alpha = small[..., 3:]
    small[..., :3] = np.where(alpha > 0, small[..., :3] / np.maximum(alpha, 1e-12), 0.0)
    return small


def _draw_panel(ax, spec: HandSpec, side: str, poses: dict[str, np.ndarray], view: _View, with_slots: bool,
                scale: float, pt: float, half: float, pixels: int) -> None:
    """Draw one posed hand (``poses``: link -> ``(4, 4)``) into ``ax`` (limits ``[-half, half]``, ``pixels``
    wide); ``pt`` = data units per point."""
    from matplotlib.colors import to_rgb

    from unidex_core.faas import faas_map
    from unidex_core.kinematics.meshes import hand_geometry, posed_vertices

    info = spec.urdf_info(side)  # type: ignore[arg-type]
    hs = spec.side(side)
    geo = hand_geometry(spec, side)
    verts, faces = posed_vertices(spec, side, poses)
    finger_of = _finger_of_links(info, spec.fingers, hs.fingertip_links)

    # --- the mesh: z-buffer, flat Lambert shading, colour by finger, outlines between links -------
    tri = view.project(verts)[faces]  # (F, 3, 3): screen x, y (data units), depth
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-15)
    front = ~geo.face_closed | (normal[:, 2] > 0)  # cull back faces of closed meshes
    normal *= np.sign(normal[:, 2:3] + 1e-12)  # face the viewer (open meshes may be wound either way)
    light = _unit(np.array([-0.35, 0.45, 1.0]))
    shade = 0.45 + 0.55 * np.clip(normal @ light, 0.0, 1.0)
    link_rgb = np.array([to_rgb(FINGER_COLOURS[finger_of.get(g.link, "palm")]) for g in geo.links]).reshape(-1, 3)
    colour = np.clip(link_rgb[geo.face_link] * shade[:, None], 0, 1)
    if geo.links:
        ax.imshow(_shaded_image(tri, front, colour, geo.face_link, half, pixels),
                  extent=(-half, half, -half, half), origin="lower", interpolation="bilinear", zorder=1)
    else:  # a URDF without visuals: a stick figure of the kinematic tree
        for j in info.joints:
            seg = view.project(np.stack([poses[j.parent][:3, 3], poses[j.child][:3, 3]]))
            c = FINGER_COLOURS[finger_of.get(j.child, "palm")]
            ax.plot(seg[:, 0], seg[:, 1], "-", color=c, lw=4, solid_capstyle="round", zorder=1)

    # --- what gets a label: fingertips always, joints (FAAS slots) in the panel with_slots ----------
    labels: list[dict] = []
    tips = view.project(np.stack([poses[t][:3, 3] for t in hs.fingertip_links]))
    ax.scatter(tips[:, 0], tips[:, 1], s=80, marker="*", c="black", edgecolors="white", linewidths=0.6, zorder=5)
    for finger, p in zip(spec.fingers, tips, strict=True):
        labels.append(dict(text=finger, anchor=p[:2], fontsize=8, colour=FINGER_COLOURS[finger], weight="bold",
                           face="white", edge=FINGER_COLOURS[finger], style="normal", tip=True))
    if with_slots:
        T_w = poses[spec.wrist_link]
        R_c = T_w[:3, :3] @ np.asarray(hs.R_wrist_canonical, float)
        o = view.project(T_w[:3, 3])
        for k, (axis_name, col) in enumerate(zip("XYZ", ("#c0392b", "#27ae60", "#2c6fbb"), strict=True)):
            e = view.project(T_w[:3, 3] + 0.22 * scale * R_c[:, k])
            ax.annotate("", e[:2], o[:2], zorder=7,
                        arrowprops=dict(arrowstyle="-|>", color=col, lw=1.3, shrinkA=0, shrinkB=0))
            ax.text(e[0], e[1], axis_name, color=col, fontsize=7, fontweight="bold", zorder=7,
                    ha="center", va="center")
        fm = faas_map(spec, side)
        mimic = set(info.mimic)
        groups: list[tuple[np.ndarray, list[tuple[int, bool]]]] = []
        for k, name in enumerate(fm.joint_names):
            p = poses[info.joint(name).child][:3, 3]
            for g in groups:
                if np.linalg.norm(g[0] - p) < 0.004:  # joints at one spot share a label
                    g[1].append((int(fm.slots[k]), name in mimic))
                    break
            else:
                groups.append((p, [(int(fm.slots[k]), name in mimic)]))
        for p3, members in groups:
            members.sort()
            all_mimic = all(m for _, m in members)
            a = view.project(p3)[:2]
            ax.plot(a[0], a[1], "o", ms=2.6, color="black", zorder=7)
            labels.append(dict(text=",".join(str(s) for s, _ in members), anchor=a, fontsize=7, colour="black",
                               weight="normal", face="#d9d9d9" if all_mimic else "white", edge="#555555",
                               style="italic" if all_mimic else "normal", tip=False))

    # --- place the labels outside the hand, apart from each other, with leader lines ---------------
    anchor = np.stack([lb["anchor"] for lb in labels])
    box = np.stack([_label_box(lb["text"], lb["fontsize"], pt) for lb in labels])
    centre = view.project(np.stack([poses[lk][:3, 3] for lk in (geo.link_names or info.links)])).mean(0)[:2]
    away = anchor - centre
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-9)
    gap = np.array([0.05 if lb["tip"] else 0.09 for lb in labels])[:, None] * scale
    start = anchor + gap * away + np.array([[0.0, 0.5]]) * box * np.array([[lb["tip"] for lb in labels]]).T
    pos = _spread_labels(start, box, obstacles=anchor)
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(list(np.stack([anchor, pos], axis=1)), colors=[lb["edge"] for lb in labels],
                                     linewidths=0.6, zorder=7.5))
    for lb, p in zip(labels, pos, strict=True):  # a plain line per label: annotate's arrows are slow to clip
        ax.text(p[0], p[1], lb["text"], ha="center", va="center", fontsize=lb["fontsize"], zorder=8,
                color=lb["colour"], fontweight=lb["weight"], fontstyle=lb["style"],
                bbox=dict(boxstyle="round,pad=0.2", fc=lb["face"], ec=lb["edge"], lw=0.5, alpha=0.95))


def _affine(scale: float, offset: float) -> str:
    """``scale * q + offset`` written short: ``q``, ``-q``, ``2q+0.1``."""
    head = {1.0: "q", -1.0: "-q"}.get(float(scale), f"{scale:g}q")
    return head + (f"{offset:+.4g}" if offset else "")


def _key_text(spec: HandSpec, side: str) -> str:
    from unidex_core.faas import faas_map, slot_label

    info = spec.urdf_info(side)  # type: ignore[arg-type]
    fm = faas_map(spec, side)
    rows = []
    for j in np.argsort(fm.slots, kind="stable"):
        name = fm.joint_names[j]
        m = info.joint(name).mimic
        tail = f"  = {m.multiplier:g}*{m.master}" + (f"{m.offset:+g}" if m.offset else "") if m else ""
        sc = "" if fm.scale[j] == 1 and fm.offset[j] == 0 else f" [slot={_affine(fm.scale[j], fm.offset[j])}]"
        rows.append(f"{int(fm.slots[j]):2d} {slot_label(int(fm.slots[j])):<16s} {name}{sc}{tail}")
    return "FAAS slot  role  joint\n" + "\n".join(rows)


def hand_picture(spec: HandSpec, path: str | Path, sides: Iterable[str] | None = None, dpi: int = 110) -> Path:
    """Write a PNG of ``spec`` to ``path``: per side, open and half-closed, with slots and fingertips.

    Args:
        sides: the sides to draw (default: every side the hand has, right first).

    Returns:
        The path written.
    """
    from unidex_core._optional import require

    require("matplotlib", "hand pictures")
    # a bare Figure on the Agg canvas: no pyplot, no global backend switch, no display needed
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from unidex_core.faas import SIDE_ORDER
    from unidex_core.kinematics.meshes import hand_geometry, posed_vertices
    from unidex_core.kinematics.numpy_fk import link_poses_numpy

    sides = [s for s in SIDE_ORDER if s in spec.sides] if sides is None else list(sides)
    if not sides:
        raise InputError(f"hand '{spec.name}': no side to draw; it has {sorted(spec.sides)}")
    for s in sides:
        spec.side(s)  # raises UnknownNameError for a side the hand lacks

    figw, rowh = 15.5, 5.6
    fig = Figure(figsize=(figw, rowh * len(sides)), dpi=dpi)
    FigureCanvasAgg(fig)
    height = rowh * len(sides)
    grid = fig.add_gridspec(len(sides), 3, width_ratios=[1, 1, 0.9], wspace=0.02, hspace=0.12,
                            left=0.01, right=0.99, bottom=0.01, top=1.0 - 0.8 / height)
    for r, side in enumerate(sides):
        info = spec.urdf_info(side)  # type: ignore[arg-type]
        hs = spec.side(side)
        q_open, q_half = preview_configurations(spec, side)
        both = link_poses_numpy(info, {n: np.stack([q_open[i], q_half[i]]) for i, n in
                                       enumerate(info.actuated_joints)}, 2)
        tips = np.stack([both[t][:, :3, 3] for t in hs.fingertip_links], axis=1)  # (2, n_tips, 3)
        T_w = both[spec.wrist_link][0]
        R_c = T_w[:3, :3] @ np.asarray(hs.R_wrist_canonical, float)
        R0 = _palm_view(R_c, T_w[:3, 3], tips[0], tips[1], azimuth=0.0, elevation=0.0)
        # turn towards the thumb side: the fingers then hide each other least
        thumb_right = 1.0 if "thumb" not in spec.fingers or \
            (tips[0, 0] - tips[0].mean(0)) @ R0[0] >= 0 else -1.0
        # frame the smallest subtree holding the wrist link and the fingertips (not a forearm above it)
        hand_links = _descendants(info, _common_ancestor(info, [spec.wrist_link, *hs.fingertip_links]))
        geo = hand_geometry(spec, side)
        keep = np.isin(geo.vertex_link, [i for i, g in enumerate(geo.links) if g.link in hand_links])
        verts, _ = posed_vertices(spec, side, both)
        origins = np.stack([both[lk][:, :3, 3] for lk in sorted(hand_links)], axis=1)  # (2, L, 3)
        verts = np.concatenate([verts[:, keep], origins], axis=1)
        panels = (("open", 0, *_VIEW_OPEN), ("half-closed (mid-range)", 1, *_VIEW_HALF))
        views = []
        size = 0.0
        for _, b, az, el in panels:
            R = _palm_view(R_c, T_w[:3, 3], tips[0], tips[1], azimuth=thumb_right * az, elevation=el)
            pr = verts[b] @ R.T
            lo, hi = pr.min(0), pr.max(0)
            views.append(_View(R, R.T @ ((lo + hi) / 2)))
            size = max(size, float(hi[0] - lo[0]), float(hi[1] - lo[1]))
        half = 0.5 * size * 1.3
        for c, ((title, b, _, _), view) in enumerate(zip(panels, views, strict=True)):
            ax = fig.add_subplot(grid[r, c])
            ax.set_xlim(-half, half)
            ax.set_ylim(-half, half)
            ax.set_aspect("equal")
            ax.set_axis_off()
            bb = ax.get_position()
            pt = 2 * half / (min(bb.width * figw, bb.height * height) * 72.0)
            pixels = int(round(min(bb.width * figw, bb.height * height) * dpi))
            _draw_panel(ax, spec, side, {k: v[b] for k, v in both.items()}, view, with_slots=(c == 0),
                        scale=size, pt=pt, half=half, pixels=pixels)
            ax.set_title(f"{side} hand, {title}", fontsize=11)
        kax = fig.add_subplot(grid[r, 2])
        kax.set_axis_off()
        kax.text(0.0, 0.98, _key_text(spec, side), family="monospace", fontsize=7.2, va="top", ha="left",
                 transform=kax.transAxes)
        kax.text(0.0, 0.0, "numbers at joints: FAAS slot (grey = mimic joint)\n"
                            "stars: fingertip links; arrows: canonical wrist frame X, Y, Z\n"
                            f"seen from the palm side; {spec.dof['joints']} joints, "
                            f"{spec.dof['active']} active",
                 fontsize=7.5, va="bottom", ha="left", transform=kax.transAxes, color="#444444")
    fig.suptitle(f"{spec.display_name} ({spec.name}) by {spec.vendor}", fontsize=14, y=1.0 - 0.1 / height,
                 va="top")
    out = Path(path)
    if out.parent and not out.parent.exists():
        raise InputError(f"cannot write picture '{out}': folder '{out.parent}' does not exist")
    fig.savefig(out, format="png", dpi=dpi, bbox_inches="tight", facecolor="white")
    return out
