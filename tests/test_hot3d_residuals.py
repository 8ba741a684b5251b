"""Fingertip residuals of the real HOT3D sample (Aria P0003, the default RGB stream, 34 frames) converted with the
shipped ``hot3d`` offsets, through convert's own path (:func:`unidex_core.pipeline.episode.retarget_clip`).

The bound of issue 14 is a mean fingertip residual of at most 10 mm per hand and side. Where it is met the test
holds it at 10 mm; where it is not, the shipped offset (the official UniDex base-joint origin, research/official_unidex.md
§1.3) does not fit these fingertips: the residual is the same from the IK's 4 and 16 starts and from the
calibration's multi-start, and auto-calibration moves those offsets 2-7 cm / 15-45 deg to reach 0-4 mm
(docs/retargeting.md). Those are held at what is achieved now (so a regression shows) and marked xfail on 10 mm.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("unidex_sources.hot3d", reason="the unidex-sources-hot3d plugin is not importable")

HANDS = ["ability", "allegro", "inspire", "leap", "oymotion", "shadow", "wuji", "xhand"]
TARGET_MM = 10.0
# (hand, side) -> measured mean residual (mm) with the shipped hot3d offset, where it exceeds 10 mm
NOT_MET = {
    ("ability", "left"): 15.7, ("ability", "right"): 31.8,
    ("inspire", "left"): 13.3, ("inspire", "right"): 11.1,
    ("oymotion", "left"): 32.5, ("oymotion", "right"): 30.9,
    ("shadow", "right"): 28.5,
    ("xhand", "left"): 16.9, ("xhand", "right"): 13.0,
}


@pytest.fixture(scope="module")
def sample():
    from conftest import SHARED

    root = SHARED / "reference" / "hot3d-sample"
    if not root.is_dir():
        pytest.skip(f"the real HOT3D sample is not at {root} (shared/reference is absent on this machine)")
    from unidex_core import registry as reg_mod
    from unidex_sources.hot3d.reader import Hot3DReader

    reg = reg_mod.build_registry(discover=True)
    missing = set(HANDS) - set(reg.hands.names())
    if missing:
        pytest.skip(f"needs the hand plugins {sorted(missing)} installed (make test installs them)")
    (seq,) = Hot3DReader().sequences(root)
    (clip,) = Hot3DReader().clips(seq)
    return reg, clip, list(clip.frames())


@pytest.fixture(scope="module")
def residuals(sample):
    """(hand, side) -> mean fingertip residual (mm) over the frames and the hand's fingers."""
    from unidex_core import registry as reg_mod
    from unidex_core.pipeline.episode import SIDES, retarget_clip

    reg, clip, frames = sample
    prev = reg_mod.set_registry(reg)
    try:
        out = {}
        for h in HANDS:
            rc = retarget_clip(clip, reg.hands.get(h), source="hot3d", frames=frames)
            res = rc.frames["retarget.residual_mm"].astype(float)  # (T, 2, 5) flattened to (T, 10)
            res = res.reshape(len(res), 2, 5)
            for si, side in enumerate(SIDES):
                out[(h, side)] = float(np.nanmean(res[:, si]))
        return out
    finally:
        reg_mod.set_registry(prev)


def _cases():
    for h in HANDS:
        for side in ("left", "right"):
            marks = []
            if (h, side) in NOT_MET:
                marks = [pytest.mark.xfail(strict=True, reason=f"{NOT_MET[h, side]} mm: the shipped hot3d offset does "
                                           "not fit these fingertips (calibration moves it cm, docs/retargeting.md)")]
            yield pytest.param(h, side, marks=marks, id=f"{h}-{side}")


@pytest.mark.reference
@pytest.mark.parametrize("hand,side", list(_cases()))
def test_shipped_offsets_give_at_most_10mm(residuals, hand, side):
    assert residuals[hand, side] <= TARGET_MM, (hand, side, residuals[hand, side])


@pytest.mark.reference
def test_residuals_stay_at_what_is_achieved(residuals):
    """Every hand and side at most its measured value (+0.5 mm): the multi-start IK keeps Leap and Wuji at 0-6 mm
    (13-15 and 2.5-4.3 mm from the rest-pose start alone)."""
    bound = {k: NOT_MET.get(k, TARGET_MM) + 0.5 for k in residuals}
    over = {k: round(v, 1) for k, v in residuals.items() if v > bound[k]}
    assert not over, over
    assert residuals["leap", "left"] < 1.0 and residuals["wuji", "right"] < 1.0, residuals
