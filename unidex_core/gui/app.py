"""The viser web GUI over a :class:`~unidex_core.gui.session.CalibrationSession`.

Six offset sliders (x, y, z in metres within +-0.3; roll, pitch, yaw in radians within +-pi), the IK
weights (log10), a frame scrubber with play, and Auto / Reset / Save buttons. Every change re-solves
the session's frames through the library's retargeting and redraws the robot hand, the human
skeleton, the scene cloud and the per-fingertip residuals. Built on the generic
:class:`~unidex_core.gui.sliders.PoseSliderApp`.
"""

from __future__ import annotations

import math

import numpy as np

from unidex_core.gui.session import CalibrationSession
from unidex_core.gui.sliders import PoseSliderApp
from unidex_core.retarget.config import WEIGHT_FIELDS
from unidex_core.specs import Offset

__all__ = ["CalibrationApp"]

_AXES = (("x", 0.3, 0.001), ("y", 0.3, 0.001), ("z", 0.3, 0.001),
         ("roll", math.pi, 0.005), ("pitch", math.pi, 0.005), ("yaw", math.pi, 0.005))


def _bones():
    from unidex_core.sources.keypoints import BONES

    return np.array(BONES)


class CalibrationApp(PoseSliderApp):
    """Serve the GUI for ``session`` on ``host:port`` (``port=0``: a free port)."""

    def __init__(self, session: CalibrationSession, host: str = "127.0.0.1", port: int = 8080,
                 save_to: str | None = None, title: str | None = None):
        self.session = session
        self.save_to = save_to
        text = (f"### {title or 'UniDex calibration'}\n{session.spec.display_name} ({session.side}) "
                f"on **{session.source}**, clip `{session.data.clip_id}`, {len(session.data.indices)} frames")
        axes = [(name, -lim, lim, step) for name, lim, step in _AXES]
        super().__init__(text, axes, session.offset.as_vector(), len(session.data.indices), host=host, port=port,
                         folder="Dummy-base offset")
        d = session.data
        ok = np.flatnonzero(d.valid)
        if len(ok):  # start from the source camera's side, closer in, looking at the hand
            target = d.keypoints[ok[0]].mean(axis=0)
            eye = d.frames[ok[0]].T_world_camera[:3, 3]
            if not np.isfinite(eye).all() or np.linalg.norm(eye - target) < 1e-3:
                eye = target + np.array([0.25, -0.25, 0.25])
            self.look_at(target + 0.6 * (eye - target), target)
        self.redraw()

    def add_controls(self, gui) -> None:
        s = self.session
        self.weight_sliders = {}
        with gui.add_folder("IK weights (log10)"):
            for name in WEIGHT_FIELDS:
                self.weight_sliders[name] = gui.add_slider(f"log10 {name}", -10.0, -2.0, 0.1,
                                                           math.log10(max(s.weights[name], 1e-10)))
                setattr(self, name, self.weight_sliders[name])  # also app.w_rest, app.w_prev, ...
        for slider in self.weight_sliders.values():
            slider.on_update(lambda _e: self._on_weights())

    # -- the pose slider hooks ----------------------------------------------------------------------
    def apply_pose(self, pose) -> None:
        self.session.set_offset(Offset.from_vector(pose))

    def auto_pose(self):
        return self.session.auto().as_vector()

    def reset_pose(self):
        self.session.reset()
        return self.session.offset.as_vector()

    def save(self):
        return self.session.save(self.save_to)

    def _on_weights(self):
        with self._lock:
            for name, slider in self.weight_sliders.items():
                self.session.set_weight(name, 10 ** slider.value)
            self.redraw()

    # -- drawing ----------------------------------------------------------------------------------
    def redraw(self, extra: str = "") -> None:
        s, i = self.session, min(self.frame, len(self.session.data.indices) - 1)
        scene = self.server.scene
        res = s.solve()
        cloud = s.scene_points(i)
        if cloud is not None:
            scene.add_point_cloud("/scene", cloud[0].astype(np.float32), (cloud[1] * 255).astype(np.uint8),
                                  point_size=0.003, precision="float32")
        kp = s.data.keypoints[i]
        if np.isfinite(kp).all():
            scene.add_point_cloud("/human/keypoints", kp.astype(np.float32), (30, 120, 255), point_size=0.008,
                                  precision="float32")
            b = _bones()
            scene.add_line_segments("/human/skeleton", kp[b].astype(np.float32), (30, 120, 255), thickness=0.003)
        mesh = s.robot_mesh(i)
        if mesh is not None:
            scene.add_mesh_simple("/robot/hand", mesh[0].astype(np.float32), mesh[1].astype(np.uint32),
                                  color=(200, 200, 205), opacity=0.85)
            scene.add_point_cloud("/robot/tips", s.robot_tips(i).astype(np.float32), (255, 60, 40), point_size=0.008,
                                  precision="float32")
        fingers = s.spec.fingers
        r = res.residual_mm[i]
        rows = (" | ".join(f"{f} {v:.1f}" for f, v in zip(fingers, r, strict=True)) if res.valid[i]
                else "hand not valid in this frame")
        mean = np.nanmean(res.residual_mm) if np.isfinite(res.residual_mm).any() else float("nan")
        off = s.offset
        self.status.content = (
            f"**mean residual: {mean:.2f} mm** (start {s.residual_initial_mm:.2f} mm)\n\n"
            f"frame {s.data.indices[i]}: {rows} (mm)\n\n"
            f"offset xyz {np.round(off.xyz, 4).tolist()} rpy {np.round(off.rpy, 4).tolist()}" + extra
        )

