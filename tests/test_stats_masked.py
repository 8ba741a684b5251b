"""Statistics of masked FAAS features: present entries only, neutral values for never-present dims.

An absent hand is stored as an identity wrist and zero joints; ``observation.faas_mask`` says which
entries are present. The numbers below are computed by hand.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from unidex_core import faas  # noqa: E402
from unidex_core.exchange import ACTION, FAAS_MASK, STATE, DatasetWriter, faas_features, load_dataset  # noqa: E402
from unidex_core.exchange._stats import (  # noqa: E402
    NEUTRAL,
    QUANTILE_KEYS,
    RunningStats,
    StatsAggregate,
    update_episode_stats,
)
from unidex_core.exchange.features import FeatureSpec  # noqa: E402

LJ = faas.JOINTS["left"].start  # a left-hand joint dim
LW = faas.WRIST["left"].start  # a left wrist dim (rotation entry: 1 in an identity wrist)
RT = faas.WRIST["right"].start + 6  # right wrist x: always present, constant 0.5
NEVER = faas.JOINTS["left"].start + 20  # a joint the robot never drives (mask always off)


def episode(left_present: list[bool], left_joint: list[float], left_wrist: list[float]) -> dict:
    n = len(left_present)
    state = np.zeros((n, faas.DIM), np.float32)
    mask = np.zeros((n, faas.DIM), bool)
    mask[:, faas.WRIST["right"]] = True
    state[:, faas.WRIST["right"]] = [1, 0, 0, 0, 1, 0, 0.5, 0, 0]
    for t, present in enumerate(left_present):
        state[t, faas.WRIST["left"]] = [1, 0, 0, 0, 1, 0, 0, 0, 0]  # identity wrist when absent
        if present:
            mask[t, faas.WRIST["left"]] = True
            mask[t, faas.JOINTS["left"].start:NEVER] = True
            state[t, LJ] = left_joint[t]
            state[t, LW] = left_wrist[t]
    return {STATE: state, ACTION: state.copy(), FAAS_MASK: mask}


# episode 0: left hand on frames 0 and 2; episode 1: on frame 1 only
EPISODES = [
    episode([True, False, True, False], [1.0, 0.0, 3.0, 0.0], [0.5, 1.0, 0.5, 1.0]),
    episode([False, True], [0.0, 8.0], [1.0, 0.25]),
]


def write(root, episodes=EPISODES, resume_after: int | None = None):
    kw: dict[str, Any] = dict(fps=30, features=faas_features(residuals=False), robot_type="toy",
                              info_extra={"source": "tests"})
    w = DatasetWriter(root, **kw)
    for e, ep in enumerate(episodes):
        if resume_after is not None and e == resume_after:
            w.close()
            w = DatasetWriter(root, resume=True, **kw)
        with w.begin_episode(f"ep{e}", batch_bytes=400) as rec:  # a few frames per spool batch
            for t in range(len(ep[STATE])):
                rec.add_frame({k: v[t] for k, v in ep.items()})
            rec.commit("task")
    w.finalize()
    return json.loads((root / "meta/stats.json").read_text())


@pytest.mark.parametrize("feature", [STATE, ACTION])
def test_absent_left_hand_is_left_out_of_the_dataset_stats(tmp_path, feature):
    st = write(tmp_path / "ds")[feature]
    # left joint: present values 1, 3 (episode 0) and 8 (episode 1); the zeros of absent frames do not count
    assert st["mean"][LJ] == pytest.approx((1 + 3 + 8) / 3)  # 4.0 (all frames: 12 / 6 = 2.0)
    assert st["std"][LJ] == pytest.approx(math.sqrt(((1 - 4) ** 2 + (3 - 4) ** 2 + (8 - 4) ** 2) / 3))
    assert (st["min"][LJ], st["max"][LJ]) == (1.0, 8.0)
    # left wrist rotation entry: present 0.5, 0.5, 0.25; the identity's 1.0 of absent frames does not count
    assert st["mean"][LW] == pytest.approx((0.5 + 0.5 + 0.25) / 3)
    assert st["max"][LW] == 0.5
    # a dim never present anywhere: neutral
    assert (st["mean"][NEVER], st["std"][NEVER], st["min"][NEVER], st["max"][NEVER]) == (0.0, 1.0, -1.0, 1.0)
    assert [st[k][NEVER] for k in QUANTILE_KEYS] == pytest.approx([-0.98, -0.8, 0.0, 0.8, 0.98])
    # a present but constant dim: its mean, std 1 (no division by zero in LeRobot's normalisation)
    assert st["mean"][RT] == 0.5 and st["std"][RT] == 1.0 and st["min"][RT] == st["max"][RT] == 0.5
    assert st["count"] == [6]  # frames, as LeRobot
    assert set(st) == {"min", "max", "mean", "std", "count", *QUANTILE_KEYS}


def test_episode_rows_hold_present_only_stats_and_resume_gives_the_same_file(tmp_path):
    fresh = write(tmp_path / "a")
    ds = load_dataset(tmp_path / "a")
    e0, e1 = ds.episode_stats(0)[STATE], ds.episode_stats(1)[STATE]
    assert e0["mean"][LJ] == pytest.approx(2.0) and e0["std"][LJ] == pytest.approx(1.0)
    assert e1["mean"][LJ] == pytest.approx(8.0) and e1["std"][LJ] == 0.0  # the true std, per episode
    assert (e1["min"][LJ], e1["max"][LJ]) == (8.0, 8.0)
    assert e0["std"][RT] == 0.0 and e0["mean"][NEVER] == 0.0 and e0["std"][NEVER] == 1.0
    assert e0["count"].tolist() == [4] and e1["count"].tolist() == [2]
    # the aggregate is rebuilt from the episodes table on resume: same numbers
    resumed = write(tmp_path / "b", resume_after=1)
    assert resumed == fresh


def test_unmasked_features_keep_all_entries(tmp_path):
    st = write(tmp_path / "ds")[FAAS_MASK]
    # float64, as lerobot 0.6
    assert st["mean"][LJ] == pytest.approx(3 / 6) and st["min"][LJ] == 0.0 and st["max"][LJ] == 1.0
    assert st["mean"][NEVER] == 0.0 and st["std"][NEVER] == 0.0  # the mask itself is not masked


def _spec(name, dtype="float32", c=3):
    return FeatureSpec(name, dtype, (c,))


def test_running_stats_pair_batches_with_the_episode_mask_in_either_order():
    x = np.array([[1.0, 5.0, 0.0], [3.0, 0.0, 0.0], [0.0, 7.0, 0.0]], np.float32)
    m = np.array([[True, True, False], [True, False, False], [False, True, False]])
    want = {"mean": [2.0, 6.0, 0.0], "std": [1.0, 1.0, 1.0], "min": [1.0, 5.0, -1.0], "max": [3.0, 7.0, 1.0]}
    orders = [(STATE, FAAS_MASK), (FAAS_MASK, STATE)]
    for order in orders:
        stats = {n: RunningStats(_spec(n, "bool" if n == FAAS_MASK else "float32"), "k") for n in order}
        other = RunningStats(_spec(STATE), "other")  # another episode: never paired with the first one's mask
        for lo, hi in ((0, 2), (2, 3)):
            for n in order:
                stats[n].update(m[lo:hi] if n == FAAS_MASK else x[lo:hi])
            other.update(x[lo:hi])
        r = stats[STATE].result()
        for k, v in want.items():
            np.testing.assert_allclose(r[k], v, err_msg=f"{order} {k}")
        assert r["count"].tolist() == [3]
        np.testing.assert_allclose(other.result()["mean"], x.mean(0))  # no mask: all entries
    # the explicit form gives the same
    stats = {STATE: RunningStats(_spec(STATE), "k2"), FAAS_MASK: RunningStats(_spec(FAAS_MASK, "bool"), "k2")}
    update_episode_stats(stats, {STATE: x, FAAS_MASK: m})
    r = stats[STATE].result()
    for k, v in want.items():
        np.testing.assert_allclose(r[k], v)
    assert not stats[STATE]._pending and not stats[STATE]._waiting


def test_aggregate_weighs_episodes_by_present_entries():
    specs = {STATE: _spec(STATE, c=2), FAAS_MASK: _spec(FAAS_MASK, "bool", c=2)}
    agg = StatsAggregate(specs)

    def ep(values, mask):
        s = {STATE: RunningStats(specs[STATE], str(values)), FAAS_MASK: RunningStats(specs[FAAS_MASK], str(values))}
        update_episode_stats(s, {STATE: np.asarray(values, np.float32), FAAS_MASK: np.asarray(mask)})
        return {n: r.result() for n, r in s.items()}

    # dim 0: 10 frames with 1 present (value 10) + 2 frames both present (values 1, 1) -> mean 4
    agg.add(ep([[10, 0]] + [[0, 0]] * 9, [[True, False]] + [[False, False]] * 9))
    agg.add(ep([[1, 0], [1, 0]], [[True, False], [True, False]]))
    r = agg.result()[STATE]
    assert r["mean"][0] == pytest.approx(4.0) and r["std"][0] == pytest.approx(math.sqrt(18.0))
    assert r["min"][0] == 1.0 and r["max"][0] == 10.0
    assert [r[k][1] for k in ("mean", "std", "min", "max")] == [NEUTRAL[k] for k in ("mean", "std", "min", "max")]
    assert r["count"].tolist() == [12]
