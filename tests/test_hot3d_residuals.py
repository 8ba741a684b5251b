"""Fingertip residuals of the real HOT3D sample (Aria P0003, the default RGB stream, 34 frames) converted with the
shipped ``hot3d`` offsets, through convert's own path (:func:`unidex_core.pipeline.episode.retarget_clip`).

The bound of issue 14: a mean fingertip residual of at most 10 mm per hand and side. Nine sides miss it with the
official UniDex offsets (11-32 mm) and Shadow left sits at 9.98 mm; their shipped offsets are refit with the
project's calibration on the first half of the frames only (``tools/hot3d_offsets.py``, which owns the split and
the procedure: its ``map`` rule, the calibration's MAP estimate with the default prior centred on the official
offset, no axis held), so the second half is held out: the bound is checked there too, and the refit is checked to
be what that procedure gives (so the held-out frames really were not in the fit).
Skipped without ``../shared/reference`` (the sample and the official URDFs).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import REPO, SHARED, load_module_from_file
from hands_support import HOT3D_REFIT

pytest.importorskip("torch")
pytest.importorskip("unidex_sources.hot3d", reason="the unidex-sources-hot3d plugin is not importable")

pytestmark = pytest.mark.reference

HANDS = ["ability", "allegro", "inspire", "leap", "oymotion", "shadow", "wuji", "xhand"]
SIDES = ("left", "right")
TARGET_MM = 10.0
# the official offsets' mean residual (mm) on the sample where it exceeds 9 mm (docs/retargeting.md: 10 mm less a
# 1 mm margin; Shadow left sits at 9.98); the test checks they are still that bad, so the refit (not a reader or
# solver change) is what meets the bound
OFFICIAL_MM = {
    ("ability", "left"): 15.7, ("ability", "right"): 31.8,
    ("inspire", "left"): 13.3, ("inspire", "right"): 11.1,
    ("oymotion", "left"): 32.5, ("oymotion", "right"): 30.9,
    ("shadow", "left"): 10.0, ("shadow", "right"): 28.5,
    ("xhand", "left"): 16.9, ("xhand", "right"): 13.0,
}
# the axes each refit leaves undetermined one by one (1-sigma over half the prior's; docs/retargeting.md, "refit
# undetermined"): the prior, not the data, keeps them near the official value
REFIT_UNDETERMINED = {
    ("ability", "left"): ["z"], ("ability", "right"): [],
    ("inspire", "left"): ["z"], ("inspire", "right"): [],
    ("oymotion", "left"): [], ("oymotion", "right"): [],
    ("shadow", "left"): ["x", "y", "z", "yaw"], ("shadow", "right"): ["x", "y", "z", "yaw"],
    ("xhand", "left"): ["x", "y", "z", "roll", "pitch", "yaw"], ("xhand", "right"): ["x", "y", "z", "roll", "yaw"],
}


@pytest.fixture(scope="module")
def tool():
    for path in (SHARED / "reference" / "hot3d-sample", SHARED / "reference" / "unidex-official"):
        if not path.is_dir():
            pytest.skip(f"{path} is absent (../shared/reference is not on this machine)")
    return load_module_from_file("hot3d_offsets", REPO / "tools" / "hot3d_offsets.py")


@pytest.fixture(scope="module")
def sample(tool):
    with tool.sample_with_hands(HANDS) as (reg, clip, frames):
        yield reg, clip, frames


@pytest.fixture(scope="module")
def shipped(tool, sample):
    """(hand, side) -> ``(T,)`` mean fingertip residual (mm) per frame with the shipped offset."""
    reg, clip, frames = sample
    return {(h, s): tool.residuals(clip, frames, reg.hands.get(h), s, reg.hands.get(h).resolve_offset(s, "hot3d"))
            for h in HANDS for s in SIDES}


def _cases():
    return [pytest.param(h, s, id=f"{h}-{s}") for h in HANDS for s in SIDES]


@pytest.mark.parametrize("hand,side", _cases())
def test_shipped_offsets_give_at_most_10mm(shipped, hand, side):
    assert np.nanmean(shipped[hand, side]) <= TARGET_MM, (hand, side, np.nanmean(shipped[hand, side]))


@pytest.mark.parametrize("hand,side", _cases())
def test_held_out_frames_at_most_10mm(tool, shipped, hand, side):
    """The second half of the frames, which the refit never saw."""
    _, held = tool.split(len(shipped[hand, side]))
    assert np.nanmean(shipped[hand, side][held]) <= TARGET_MM, (hand, side, np.nanmean(shipped[hand, side][held]))


def test_the_refit_sides_are_those_the_official_offsets_miss(tool, sample):
    """The official offsets (read from the reference URDFs) still give what docs/retargeting.md reports (over 9 mm)
    exactly where the shipped ones are refit; every other side ships the official value."""
    reg, clip, frames = sample
    assert set(OFFICIAL_MM) == set(HOT3D_REFIT)
    for h in HANDS:
        spec = reg.hands.get(h)
        for s in SIDES:
            official = tool.official_offset(h, s)
            if (h, s) not in HOT3D_REFIT:
                assert np.allclose(spec.resolve_offset(s, "hot3d").as_vector(), official.as_vector(), atol=1e-12)
                continue
            r = float(np.nanmean(tool.residuals(clip, frames, spec, s, official)))
            assert r == pytest.approx(OFFICIAL_MM[h, s], abs=0.3), (h, s, r)


@pytest.mark.parametrize("hand,side", sorted(HOT3D_REFIT), ids=[f"{h}-{s}" for h, s in sorted(HOT3D_REFIT)])
def test_refit_is_the_first_half_calibration(tool, sample, hand, side):
    """The shipped offset is the calibration on the first half of the frames (from the official offset, its prior
    centred there, no axis held: the tool's ``map`` rule), to the 0.1 mm / 1e-5 rad hand.toml keeps: the held-out
    half was not fitted. The axes it leaves undetermined are those docs/retargeting.md lists."""
    reg, _, frames = sample
    spec = reg.hands.get(hand)
    fit_idx, _ = tool.split(len(frames))
    fit, hold = tool.refit(spec, side, frames, fit_idx, tool.official_offset(hand, side))
    assert hold == []
    A, B = fit.offset.matrix(), spec.resolve_offset(side, "hot3d").matrix()
    again = ("the calibration on frames 0-16 no longer gives the shipped offset (a change of calibrate_offset?): "
             "rerun tools/hot3d_offsets.py --markdown (and --compare-rules), update the hot3d entries in hand.toml, "
             f"HOT3D_REFIT and the tables in docs/retargeting.md; now {fit.offset}")
    assert np.linalg.norm(A[:3, 3] - B[:3, 3]) < 0.5e-3, again
    assert np.allclose(A[:3, :3], B[:3, :3], atol=2e-3), again
    assert fit.summary()["undetermined"] == REFIT_UNDETERMINED[hand, side], again
