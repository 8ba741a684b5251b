"""``unidex view``: a viser web viewer of a converted dataset, one frame at a time.

The scene is in the source's **world** frame: the frame's camera (``observation.T_world_camera``; the
identity when the dataset has none) is a frustum carrying the camera image, the point cloud hangs under
it (it is stored in the camera frame), and the robot hand of each present side is posed from the stored
FAAS state (:func:`unidex_core.viewer.pose.pose_frame`): one mesh per URDF link (the hand's visual
geometry, :func:`unidex_core.kinematics.meshes.hand_geometry`, uploaded once), moved per frame by its
``T_world_link``; the fingertips are dots coloured by their retargeting residual (green 0 mm -> red
>= :data:`RED_MM`). Datasets store no human fingertip targets (only the residual distance to them), so
the viewer shows residuals, not targets.

The panel: an episode picker (with the task text), the frame scrubber with play (at the dataset's fps),
the frame's residuals and convergence, its camera images, and the FAAS slot values. The scene and panel
follow the same viser stack as the calibration GUI (:mod:`unidex_core.gui`).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from unidex_core import faas
from unidex_core._optional import require
from unidex_core.viewer.frames import DatasetFrames, ViewFrame
from unidex_core.viewer.pose import PosedSide, pose_frame, residual_table, slot_table

if TYPE_CHECKING:
    from viser import GuiImageHandle, LabelHandle, MeshHandle, PointCloudHandle

__all__ = ["DatasetViewer", "ViewState", "MAX_DROPDOWN", "RED_MM", "ROBOT_RGB"]

MAX_DROPDOWN = 1000
"""Up to this many episodes the picker is a dropdown listing them with their tasks, above it a number box."""
RED_MM = 20.0
"""A fingertip residual at or above this is drawn full red."""
ROBOT_RGB = (200, 200, 205)
"""The robot's colour, as in the calibration GUI and the aligned images."""
TARGETS_NOTE = "human fingertip targets are not stored in UniDex datasets: residuals only"


def residual_rgb(mm: float) -> tuple[int, int, int]:
    """Green (0 mm) to red (>= :data:`RED_MM`); grey when unknown (NaN)."""
    if not np.isfinite(mm):
        return (150, 150, 150)
    a = float(np.clip(mm / RED_MM, 0.0, 1.0))
    return (int(40 + 215 * a), int(200 * (1 - a) + 40 * a), 40)


@dataclass
class ViewState:
    """What the viewer shows now (server side).

    Attributes:
        episode, frame: the episode and its frame (0-based).
        hand: the robot hand drawn (None when the dataset's hand is not installed).
        data: the frame as read (:class:`~unidex_core.viewer.frames.ViewFrame`).
        posed: side -> :class:`~unidex_core.viewer.pose.PosedSide` for the present sides.
        sent: ``(side, link)`` -> ``(4, 4)`` the ``T_world_link`` sent to the browser (visible links only).
    """

    episode: int = -1
    frame: int = -1
    hand: str | None = None
    data: ViewFrame | None = None
    posed: dict[str, PosedSide] = field(default_factory=dict)
    sent: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)


def _T(handle_wxyz, handle_pos) -> np.ndarray:
    from unidex_core.geometry import rotation_from_quaternion

    T = np.eye(4)
    T[:3, :3] = rotation_from_quaternion(np.asarray(handle_wxyz, float), order="wxyz")
    T[:3, 3] = handle_pos
    return T


class DatasetViewer:
    """Serve the viewer of the dataset at ``root`` (or a :class:`DatasetFrames`) on ``host:port``.

    Args:
        episode: the episode shown first.
        port: ``0`` picks a free port (viser moves to the next free port when ``port`` is taken).
        registry: the hands to pose (default: the process registry).
        max_points: at most this many cloud points are sent per frame (an even subsample).
    """

    def __init__(self, root, episode: int = 0, host: str = "127.0.0.1", port: int = 8080, registry=None,
                 max_points: int = 30000):
        viser = require("viser", "the dataset viewer")
        self._tf = require("viser.transforms", "the dataset viewer")
        self.frames = root if isinstance(root, DatasetFrames) else DatasetFrames(root)
        fr = self.frames
        first = fr.check_episode(episode)
        if registry is None:
            from unidex_core.registry import get_registry

            registry = get_registry()
        self.registry = registry
        self.max_points = int(max_points)
        self.state = ViewState()
        self._lock = threading.RLock()
        self._playing = False
        self._switching = False
        self._links: dict[tuple[str, str, str], MeshHandle] = {}  # (hand, side, link) -> mesh handle
        self._tips: dict[str, PointCloudHandle] = {}
        self._labels: dict[tuple[str, str], LabelHandle] = {}
        self._fov, self._aspect = self._camera_model()
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        gui = self.server.gui
        n = fr.num_episodes
        gui.add_markdown(f"### UniDex dataset viewer\n`{fr.root}`: {n} episodes, {fr.ds.num_frames} frames "
                         f"at {fr.ds.fps} fps" + ("" if fr.has_cloud else "; no point clouds")
                         + ("" if fr.ds.complete else "; **incomplete** (conversion not finished)"))
        if n <= MAX_DROPDOWN:
            self._labels_ep: list[str] | None = [self._episode_label(e) for e in range(n)]
            self.picker = gui.add_dropdown("episode", self._labels_ep, initial_value=self._labels_ep[first])
        else:
            self._labels_ep = None
            self.picker = gui.add_number("episode", first, min=0, max=n - 1, step=1)
        self.episode_md = gui.add_markdown("")
        self.scrubber = gui.add_slider("frame", 0, max(1, fr.length(first) - 1), 1, 0)
        self.play = gui.add_checkbox("play", False)
        self.status = gui.add_markdown("")
        self.images: dict[str, GuiImageHandle] = {}
        for key in fr.video_keys:
            h, w = fr.ds.video_features[key].shape[:2]
            self.images[key] = gui.add_image(np.zeros((h, w, 3), np.uint8),
                                             label=key.removeprefix("observation.images."))
        with gui.add_folder("FAAS slots (current frame)"):
            self.slots_md = gui.add_markdown("")
        self.camera = self.server.scene.add_frame("/camera", show_axes=True, axes_length=0.05, axes_radius=0.002)
        self.picker.on_update(lambda _e: self._on_episode())
        self.scrubber.on_update(lambda _e: self._on_frame())
        self.play.on_update(lambda _e: self._on_play())
        self.show(first, 0)
        self._initial_view()

    # -- what is shown ------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.port}"

    def _episode_label(self, e: int) -> str:
        task = self.frames.task(e)
        return f"{e}: {task if len(task) <= 70 else task[:67] + '...'}"

    def _camera_model(self) -> tuple[float, float]:
        """Vertical fov (rad) and aspect of the frustum: the images' ``K`` in meta/unidex.json, else 60 deg, 4:3."""
        info = (self.frames.ds.unidex or {}).get("images") or {}
        K, size = info.get("K"), info.get("size")
        if K is None or size is None:
            return math.radians(60), 4 / 3
        try:
            K = np.asarray(K, float)
            side = float(size[0] if isinstance(size, (list, tuple)) else size)
            return 2 * math.atan(0.5 * side / K[1, 1]), 1.0
        except (TypeError, ValueError, IndexError):
            return math.radians(60), 4 / 3

    def _hand_meshes(self, hand: str, side: str) -> dict[str, MeshHandle]:
        """The link meshes of ``hand``'s ``side`` (created on first use, hidden until posed)."""
        from unidex_core.kinematics.meshes import hand_geometry

        have = {k[2]: v for k, v in self._links.items() if k[:2] == (hand, side)}
        if have:
            return have
        spec = self.registry.hands.get(hand)
        for g in hand_geometry(spec, side).links:
            mh = self.server.scene.add_mesh_simple(f"/robot/{hand}/{side}/{g.link}", g.vertices.astype(np.float32),
                                                   g.faces.astype(np.uint32), color=ROBOT_RGB, visible=False)
            self._links[(hand, side, g.link)] = have[g.link] = mh
        return have

    def show(self, episode: int, frame: int) -> ViewState:
        """Read, pose and draw ``frame`` of ``episode``; returns the new :class:`ViewState`."""
        with self._lock, self.server.atomic():  # the browser applies one frame's updates together
            fr = self.frames
            episode = fr.check_episode(episode)
            frame = int(np.clip(frame, 0, fr.length(episode) - 1))
            data = fr.frame(episode, frame)
            hand = fr.hand_of(episode, self.registry.hands.names())
            spec = self.registry.hands.get(hand) if hand else None
            posed = pose_frame(spec, data.state, data.mask, data.T_world_camera) if spec is not None else {}
            scene = self.server.scene
            self.camera.wxyz = self._tf.SO3.from_matrix(data.T_world_camera[:3, :3]).wxyz
            self.camera.position = data.T_world_camera[:3, 3]
            img = next(iter(data.images.values()), None)
            scene.add_camera_frustum("/camera/frustum", self._fov, self._aspect, scale=0.05, image=img,
                                     color=(60, 60, 60), thickness=0.0015)
            if data.cloud is not None:
                pts = data.cloud
                if len(pts) > self.max_points:
                    pts = pts[np.linspace(0, len(pts) - 1, self.max_points).astype(np.int64)]
                scene.add_point_cloud("/camera/cloud", pts[:, :3].astype(np.float32),
                                      (np.clip(pts[:, 3:6], 0, 1) * 255).astype(np.uint8), point_size=0.003,
                                      precision="float32")
            sent: dict[tuple[str, str], np.ndarray] = {}
            res = residual_table(fr.residual_names, data.residual_mm)
            labelled: set[tuple[str, str]] = set()
            for (h, side, _link), mh in self._links.items():  # hide what this frame does not pose
                if (h != hand or side not in posed) and mh.visible:
                    mh.visible = False
            for side in faas.SIDE_ORDER:
                p = posed.get(side)
                tips = self._tips.get(side)
                if p is None:
                    if tips is not None and tips.visible:
                        tips.visible = False
                    continue
                assert hand is not None and spec is not None  # a side is posed only with its hand installed
                for link, mh in self._hand_meshes(hand, side).items():
                    T = p.T_world_link[link]
                    mh.wxyz = self._tf.SO3.from_matrix(T[:3, :3]).wxyz
                    mh.position = T[:3, 3]
                    if not mh.visible:
                        mh.visible = True
                    sent[(side, link)] = _T(mh.wxyz, mh.position)
                mm = [res.get(f"{side}.{f}", float("nan")) for f in spec.fingers]
                colors = np.array([residual_rgb(v) for v in mm], np.uint8)
                self._tips[side] = scene.add_point_cloud(f"/robot/tips/{side}", p.tips_world.astype(np.float32),
                                                         colors, point_size=0.008, precision="float32")
                for f, v, xyz in zip(spec.fingers, mm, p.tips_world, strict=True):
                    text = f"{f} {v:.1f} mm" if np.isfinite(v) else f
                    labelled.add((side, f))
                    lab = self._labels.get((side, f))
                    if lab is None:
                        self._labels[(side, f)] = scene.add_label(f"/robot/tip_labels/{side}/{f}", text,
                                                                  position=xyz, font_screen_scale=0.7)
                    else:  # update in place: cheaper than a new node
                        lab.text, lab.position = text, xyz
                        if not lab.visible:
                            lab.visible = True
            for key, lab in self._labels.items():  # absent sides, or fingers another hand had
                if key not in labelled and lab.visible:
                    lab.visible = False
            self.state = ViewState(episode, frame, hand, data, posed, sent)
            self._panel(data, spec, posed, res)
            for name, handle in self.images.items():
                if name in data.images:
                    handle.image = data.images[name]
            return self.state

    def _panel(self, data: ViewFrame, spec, posed, res) -> None:
        fr, e = self.frames, data.episode
        n = fr.length(e)
        hand = self.state.hand
        sides = ", ".join(posed) or "none"
        if spec is None:
            hand_txt = "hand: not installed (the robot is not drawn)"
        else:
            hand_txt = f"hand: **{spec.display_name}** (`{hand}`), sides in this frame: {sides}"
        self.episode_md.content = (f"**episode {e}** `{fr.key(e) or '-'}`, {n} frames\n\n"
                                   f"task: *{fr.task(e)}*\n\n{hand_txt}")
        lines = [f"**frame {data.frame} / {n - 1}** ({data.timestamp:.2f} s)"]
        if res:
            lines.append("residual (mm): " + ", ".join(f"{k} {v:.1f}" for k, v in res.items()))
        elif data.residual_mm is None:
            lines.append("no residuals in this dataset")
        if data.converged is not None:
            lines.append("converged: " + ", ".join(f"{s} {'yes' if c else 'no'}"
                                                   for s, c, present in zip(faas.SIDE_ORDER, data.converged,
                                                                            (data.present(s) for s in faas.SIDE_ORDER),
                                                                            strict=True)
                                                   if present))
        if not fr.has_cloud:
            lines.append("no point cloud in this dataset")
        lines.append(f"*{TARGETS_NOTE}*")
        self.status.content = "\n\n".join(lines)
        if spec is None:
            self.slots_md.content = "(hand not installed)"
            return
        rows = slot_table(spec, data.state, data.mask)
        self.slots_md.content = "| slot | right | left |\n|---|---|---|\n" + "\n".join(
            f"| {a} | {r} | {left} |" for a, r, left in rows)

    def _initial_view(self) -> None:
        """Look from above and behind the first frame's camera at its hands (else its cloud; the camera's -y is up)."""
        d = self.state.data
        if d is None:  # no frame shown yet
            return
        T = d.T_world_camera
        up = -T[:3, 1]
        if self.state.posed:
            target = np.mean([p.T_world_base[:3, 3] for p in self.state.posed.values()], axis=0)
        elif d.cloud is not None and len(d.cloud):
            target = T[:3, :3] @ np.median(d.cloud[:, :3], axis=0) + T[:3, 3]
        else:
            target = T[:3, 3] + 0.5 * T[:3, 2]
        eye = T[:3, 3] + 0.3 * up + 0.15 * T[:3, 0] - 0.1 * T[:3, 2]  # above, right of and behind the camera
        eye = target + 0.5 * (eye - target)
        self.server.scene.set_up_direction(tuple(float(v) for v in up))
        cam = self.server.initial_camera
        cam.position = tuple(float(v) for v in eye)
        cam.look_at = tuple(float(v) for v in target)
        cam.up = tuple(float(v) for v in up)

    # -- controls -----------------------------------------------------------------------------------
    def _picked(self) -> int:
        v = self.picker.value
        if self._labels_ep is not None:
            return self._labels_ep.index(v)
        return int(round(float(v)))

    def _on_episode(self) -> None:
        with self._lock:
            e = self._picked()
            if e == self.state.episode:
                return
            n = self.frames.length(e)
            self._switching = True
            try:
                self.scrubber.max = max(1, n - 1)
                self.scrubber.value = 0
            finally:
                self._switching = False
            self.show(e, 0)

    def _on_frame(self) -> None:
        if self._switching:
            return
        with self._lock:
            self.show(self.state.episode, int(self.scrubber.value))

    def _on_play(self) -> None:
        if self.play.value and not self._playing:
            self._playing = True
            threading.Thread(target=self._player, daemon=True).start()

    def _player(self) -> None:
        try:
            while self.play.value:
                t0 = time.time()
                n = self.frames.length(self.state.episode)
                self.scrubber.value = (int(self.scrubber.value) + 1) % n
                time.sleep(max(0.0, 1.0 / self.frames.fps - (time.time() - t0)))
        finally:
            self._playing = False

    def stop(self) -> None:
        self.play.value = False
        self.server.stop()
        self.frames.close()
