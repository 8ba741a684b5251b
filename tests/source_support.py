"""What the source reader tests share: a fixture's frames by sequence, and a hand checked against the keypoints
the fixture's writer stored."""

from __future__ import annotations

import numpy as np
import pytest


def frames_by_seq(reader, root) -> dict:
    """Sequence id -> its frames in clip order, as the reader's clips yield them (a frame two clips hold comes
    twice, so a test of ``[f.index ...]`` sees it)."""
    out: dict = {}
    for clip in reader.clips(root):
        out.setdefault(clip.sequence.id, []).extend(clip.frames())
    return out


def hand_matches(hand, expected, tol: float) -> bool:
    """Assert that ``hand`` (a ``HandObs``) is what the fixture stored for it: ``expected`` ``(21, 3)`` keypoints
    (world, metres), all NaN where the hand is absent, which the hand must then be too (not valid, NaN keypoints).
    Returns whether the hand is present, so that the caller goes on to check its wrist."""
    expected = np.asarray(expected)
    if np.isnan(expected).all():
        assert not hand.valid and np.isnan(hand.keypoints).all()
        return False
    assert hand.valid
    assert np.abs(hand.keypoints - expected).max() < tol
    return True


def fixture_frames(reader, fx, fps: float, K, size, camera_atol: float) -> dict:
    """The reader's frames of a per-sequence synthetic fixture (``fx.sequences``, ``fx.T_world_camera[sid][i]``,
    three frames a sequence, as the HOI4D and TACO writers store them), after asserting what every such fixture
    must give: the reader protocol, the sequences sorted by id with their frame count and ``fps``, no problem,
    frames 0-2 of each once, and per frame the stored camera pose, ``K``, image ``size`` and ``index / fps``
    timestamp. Returns :func:`frames_by_seq`."""
    from unidex_core.sources import SourceReader

    assert isinstance(reader, SourceReader)
    seqs = reader.sequences(fx.root)
    assert [s.id for s in seqs] == sorted(fx.sequences)
    assert all(s.num_frames == 3 and s.fps == pytest.approx(fps) for s in seqs)
    assert reader.problems(fx.root) == []
    got = frames_by_seq(reader, fx.root)
    assert set(got) == set(fx.sequences)
    for sid, frames in got.items():
        assert [f.index for f in frames] == [0, 1, 2]
        for f in frames:
            np.testing.assert_allclose(f.T_world_camera, fx.T_world_camera[sid][f.index], atol=camera_atol)
            np.testing.assert_allclose(f.K, K)
            assert f.image_size == size and f.timestamp_s == pytest.approx(f.index / fps)
    return got


def source_cli(unidex_registry, *plugins):
    """``invoke(*args)``: the ``unidex`` command line (click's CliRunner, exceptions not caught, arguments as
    strings) on a registry of only ``plugins`` (``unidex_registry`` is conftest's fixture)."""
    from click.testing import CliRunner

    from unidex_core.cli import cli

    unidex_registry(*plugins)
    runner = CliRunner()

    def invoke(*args):
        return runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)

    return invoke
