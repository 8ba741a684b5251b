"""A small generic viser app: six pose sliders, a frame scrubber with play, Auto / Reset / Save and a status line.

Subclasses say what the six numbers mean (:meth:`PoseSliderApp.apply_pose`), how to fit them
(:meth:`auto_pose`), reset and save them, and draw the scene of one frame (:meth:`redraw`). Used by
the retargeting calibration (:class:`unidex_core.gui.app.CalibrationApp`, the dummy-base offset) and
by capture plugins (e.g. a capture rig's camera-to-tracker transform). The page layout, top to
bottom: the title text, the pose sliders (first on the page), any extra controls of the subclass,
the frame scrubber, play, the three buttons, the status text.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence

import numpy as np

from unidex_core._optional import require

__all__ = ["PoseSliderApp", "SliderAxis"]

SliderAxis = tuple[str, float, float, float]
"""``(label, low, high, step)`` of one slider."""


class PoseSliderApp:
    """Serve the GUI on ``host:port`` (``port=0``: a free port).

    Args:
        title: markdown shown at the top.
        axes: six ``(label, low, high, step)``, in the order of the pose vector.
        pose: the initial six numbers (clipped into the slider ranges for display only).
        num_frames: frames the scrubber walks through.
        folder: label of the slider folder.
        auto_label: text of the automatic-fit button.
    """

    def __init__(self, title: str, axes: Sequence[SliderAxis], pose: Sequence[float], num_frames: int,
                 host: str = "127.0.0.1", port: int = 8080, folder: str = "Pose", auto_label: str = "Auto calibrate"):
        viser = require("viser", "the calibration GUI")
        if len(axes) != 6 or len(pose) != 6:
            from unidex_core.errors import InputError

            raise InputError(f"a pose slider app needs 6 axes and 6 numbers, got {len(axes)} and {len(pose)}")
        self.axes: list[SliderAxis] = [(str(n), float(lo), float(hi), float(st)) for n, lo, hi, st in axes]
        self.num_frames = max(1, int(num_frames))
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.frame = 0
        self.saved_path = None
        self._lock = threading.RLock()
        self._updating = False
        self._playing = False
        gui = self.server.gui
        gui.add_markdown(title)
        with gui.add_folder(folder):
            self.sliders = [gui.add_slider(name, lo, hi, step, float(np.clip(v, lo, hi)))
                            for (name, lo, hi, step), v in zip(self.axes, pose, strict=True)]
        self.add_controls(gui)
        self.scrubber = gui.add_slider("frame", 0, self.num_frames - 1, 1, 0)
        self.play = gui.add_checkbox("play", False)
        self.auto_btn = gui.add_button(auto_label)
        self.reset_btn = gui.add_button("Reset to default")
        self.save_btn = gui.add_button("Save")
        self.status = gui.add_markdown("")
        for s in self.sliders:
            s.on_update(lambda _e: self._on_pose())
        self.scrubber.on_update(lambda _e: self._on_frame())
        self.play.on_update(lambda _e: self._on_play())
        self.auto_btn.on_click(lambda _e: self._on_auto())
        self.reset_btn.on_click(lambda _e: self._on_reset())
        self.save_btn.on_click(lambda _e: self._on_save())

    # -- what subclasses implement ------------------------------------------------------------------
    def add_controls(self, gui) -> None:
        """Extra controls between the pose sliders and the frame scrubber (none by default)."""

    def apply_pose(self, pose: np.ndarray) -> None:  # pragma: no cover - abstract
        """The user moved a slider: ``pose`` (6,) holds every slider's value."""
        raise NotImplementedError

    def auto_pose(self) -> Sequence[float]:  # pragma: no cover - abstract
        """Run the automatic fit; return the six numbers it found (the app moves the sliders)."""
        raise NotImplementedError

    def reset_pose(self) -> Sequence[float]:  # pragma: no cover - abstract
        """Go back to the default; return its six numbers."""
        raise NotImplementedError

    def save(self):  # pragma: no cover - abstract
        """Write the current result; return the path written."""
        raise NotImplementedError

    def redraw(self, extra: str = "") -> None:  # pragma: no cover - abstract
        """Draw frame ``self.frame`` and set ``self.status.content`` (``extra`` appended to it)."""
        raise NotImplementedError

    # -- plumbing -----------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def pose(self) -> np.ndarray:
        """``(6,)`` the sliders' values."""
        return np.array([float(s.value) for s in self.sliders])

    def _on_pose(self):
        if self._updating:
            return
        with self._lock:
            self.apply_pose(self.pose)
            self.redraw()

    def _on_frame(self):
        with self._lock:
            self.frame = int(self.scrubber.value)
            self.redraw()

    def _on_play(self):
        if self.play.value and not self._playing:
            self._playing = True
            threading.Thread(target=self._player, daemon=True).start()

    def _player(self):
        while self.play.value:
            time.sleep(1 / 10)
            self.scrubber.value = (int(self.scrubber.value) + 1) % self.num_frames
        self._playing = False

    def set_sliders(self, pose: Sequence[float]) -> None:
        """Move the sliders to ``pose`` without re-applying it."""
        self._updating = True
        try:
            for s, (_, lo, hi, _), v in zip(self.sliders, self.axes, pose, strict=True):
                s.value = float(np.clip(v, lo, hi))
        finally:
            self._updating = False

    def _on_auto(self):
        with self._lock:
            self.status.content = "running the automatic fit ..."
            self.set_sliders(self.auto_pose())
            self.redraw()

    def _on_reset(self):
        with self._lock:
            self.set_sliders(self.reset_pose())
            self.redraw()

    def _on_save(self):
        with self._lock:
            self.saved_path = self.save()
            self.redraw(extra=f"\n\nsaved to `{self.saved_path}`")

    def look_at(self, eye, target) -> None:
        """Point the viewer (initial camera and every connecting client) from ``eye`` at ``target`` (world)."""
        eye_t = tuple(float(v) for v in eye)
        target_t = tuple(float(v) for v in target)
        self.server.initial_camera.position = eye_t
        self.server.initial_camera.look_at = target_t

        @self.server.on_client_connect
        def _(client) -> None:
            client.camera.position = eye_t
            client.camera.look_at = target_t

    def stop(self) -> None:
        self.play.value = False
        self.server.stop()


def serve_gui(make_app, host: str, label: str) -> None:
    """Warn when ``host`` is not loopback, build the app with ``make_app()`` and serve it until Ctrl+C.

    Shared by the ``unidex calibrate`` and capture-rig calibration commands.
    """
    import time

    import click

    if host not in ("127.0.0.1", "localhost", "::1"):
        click.echo(f"warning: serving on {host}: anyone who can reach this machine can use the GUI", err=True)
    app = make_app()
    click.echo(f"{label} on http://{host}:{app.port}  (Ctrl+C to stop; press Save in the GUI to keep it)")
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        app.stop()
