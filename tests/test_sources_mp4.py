"""MP4 headers: frame count, frame rate and size without a decoder."""

from __future__ import annotations

import numpy as np
import pytest

from optional_support import require_optional
from unidex_core.errors import InputError
from unidex_core.sources.mp4 import mp4_info, write_mp4_header


@pytest.mark.parametrize("fps", [30.0, 25.0, 15.0])
def test_header_round_trip(tmp_path, fps):
    p = write_mp4_header(tmp_path / "v.mp4", 7, fps, (64, 48))
    info = mp4_info(p)
    assert (info.num_frames, info.size) == (7, (64, 48)) and info.fps == pytest.approx(fps)


def test_not_an_mp4(tmp_path):
    (tmp_path / "x.mp4").write_bytes(b"\x00\x00\x00\x08free" + b"junk" * 3)
    with pytest.raises(InputError, match="x.mp4"):
        mp4_info(tmp_path / "x.mp4")
    with pytest.raises(InputError, match="cannot read"):
        mp4_info(tmp_path / "missing.mp4")


def test_real_encoded_video(tmp_path):
    av = require_optional("av", "PyAV is not installed (the encoded-video cross-check)")
    path = tmp_path / "real.mp4"
    with av.open(str(path), "w") as c:
        s = c.add_stream("mpeg4", rate=15)
        s.width, s.height, s.pix_fmt = 32, 24, "yuv420p"
        for i in range(5):
            for pkt in s.encode(av.VideoFrame.from_ndarray(np.full((24, 32, 3), 40 * i, np.uint8), format="rgb24")):
                c.mux(pkt)
        for pkt in s.encode():
            c.mux(pkt)
    info = mp4_info(path)
    assert (info.num_frames, info.size) == (5, (32, 24)) and info.fps == pytest.approx(15.0)
