"""The ``cap-calibrate`` web GUI: six sliders move the Vision Pro hand skeleton onto the RealSense point cloud.

Built on the core's generic :class:`unidex_core.gui.sliders.PoseSliderApp` (the same framework as the
retargeting calibration). The sliders are ``T_RS_VP``'s x, y, z (metres, +-0.5 m around the start) and
roll, pitch, yaw (radians); the scene is drawn in the RealSense camera frame (OpenCV axes, so "up" is -y).
"""

from __future__ import annotations

import math

import numpy as np

from unidex_core.gui.sliders import PoseSliderApp
from unidex_sources.unidex_cap.calib_session import RigCalibrationSession
from unidex_sources.unidex_cap.fit import HAND_CAPSULES

__all__ = ["RigCalibrationApp"]

_BONES = np.array([(a, b) for a, b, _ in HAND_CAPSULES])
_COLOURS = {"right": (255, 90, 40), "left": (40, 140, 255)}


class RigCalibrationApp(PoseSliderApp):
    """Serve the rig-calibration GUI for ``session`` on ``host:port`` (``port=0``: a free port)."""

    def __init__(self, session: RigCalibrationSession, host: str = "127.0.0.1", port: int = 8080,
                 save_to: str | None = None):
        self.session = session
        self.save_to = save_to
        p = session.pose
        axes = [(n, float(v - 0.5), float(v + 0.5), 0.001) for n, v in zip(("x", "y", "z"), p[:3], strict=True)]
        axes += [(n, -math.pi, math.pi, 0.002) for n in ("roll", "pitch", "yaw")]
        title = (f"### UniDex-Cap rig calibration\nsession `{session.seq.id}` ({session.seq.path.name}), mount "
                 f"**{session.mount}**, {len(session.indices)} frames. Move the skeleton onto the hand's points "
                 "(T_RS_VP: Vision Pro frame in the RealSense frame), or press Auto.")
        super().__init__(title, axes, [float(v) for v in p], len(session.indices), host=host, port=port,
                         folder="T_RS_VP", auto_label="Auto fit (robust ICP)")
        self.server.scene.set_up_direction("-y")
        self.redraw()

    def apply_pose(self, pose) -> None:
        self.session.set_pose(pose)

    def auto_pose(self):
        self.session.auto()
        return self.session.pose

    def reset_pose(self):
        self.session.reset()
        return self.session.pose

    def save(self):
        return self.session.save(self.save_to)

    def redraw(self, extra: str = "") -> None:
        s, i = self.session, min(self.frame, len(self.session.indices) - 1)
        scene = self.server.scene
        pts, col = s.cloud(i)
        scene.add_point_cloud("/realsense/points", pts.astype(np.float32), (np.asarray(col) * 255).astype(np.uint8),
                              point_size=0.002, precision="float32")
        for side, J in s.skeleton_rs(i).items():
            scene.add_point_cloud(f"/vision_pro/{side}/joints", J.astype(np.float32), _COLOURS[side],
                                  point_size=0.006, precision="float32")
            scene.add_line_segments(f"/vision_pro/{side}/bones", J[_BONES].astype(np.float32), _COLOURS[side],
                                    thickness=0.004)
        med, inl = s.residual()
        v = s.pose
        self.status.content = (
            f"**median distance: {med:.2f} mm** (start {s.residual_initial_mm:.2f} mm), {inl * 100:.0f}% of the "
            f"near points within 5 mm\n\nframe {s.stems[i]}\n\n"
            f"xyz {np.round(v[:3], 4).tolist()} m, rpy {np.round(v[3:], 4).tolist()} rad" + extra)
