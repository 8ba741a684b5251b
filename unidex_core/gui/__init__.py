"""Human-in-the-loop calibration: a session (pure state + the library's retargeting) and a viser GUI."""

from unidex_core.gui.session import CalibrationSession, parse_frame_range

__all__ = ["CalibrationSession", "parse_frame_range"]
