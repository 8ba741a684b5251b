"""Retargeting (issue 4): the batched fingertip IK, the sequence pass, offset calibration and ``unidex retarget``.

Runs on the template's example hand (3 fingers, one mimic joint) and on one real hand when an installed
plugin registers it (skipped otherwise). Targets come from in-limit configurations through our FK.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from unidex_core.errors import InputError  # noqa: E402
from unidex_core.geometry import rotation_angle, transform_from_xyz_rpy  # noqa: E402
from unidex_core.specs import Offset  # noqa: E402
from unidex_core.testing.conformance import random_configurations  # noqa: E402

REAL_HANDS = ("inspire", "allegro", "shadow", "leap", "xhand", "ability", "oymotion", "wuji")


@pytest.fixture(scope="module")
def real_spec():
    """The first real hand an installed plugin registers (prefers Inspire: it has mimic joints)."""
    from unidex_core import registry

    reg = registry.build_registry(discover=True)
    names = set(reg.hands.names())
    for name in REAL_HANDS:
        if name in names:
            return reg.hands.get(name)
    pytest.skip(f"no real hand registered (looked for {', '.join(REAL_HANDS)}; installed: {sorted(names) or 'none'})")


@pytest.fixture(params=["example", "real"])
def hand(request, example_spec):
    return example_spec if request.param == "example" else request.getfixturevalue("real_spec")


def build(spec, side="right", **kw):
    from unidex_core.retarget import RetargetConfig

    kw.setdefault("offset", Offset())
    return RetargetConfig(hand=spec, side=side, **kw).build()


def random_poses(n, seed=1):
    """``(n, 4, 4)`` wrist poses: random rotations and translations within 0.5 m."""
    rng = np.random.default_rng(seed)
    return transform_from_xyz_rpy(rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-np.pi, np.pi, (n, 3)))


def world_targets(rt, q, T_world_hand, T_hand_base=None):
    """Fingertips of ``q`` ``(N, n)`` in the world: ``T_world_hand @ T_hand_base @ p_base``."""
    p = rt.model.fingertips(torch.as_tensor(q, dtype=torch.float64)).numpy()
    T = T_world_hand @ (rt.T_hand_base if T_hand_base is None else T_hand_base)
    return np.einsum("nij,nkj->nki", T[:, :3, :3], p) + T[:, None, :3, 3]


def in_limit_problem(rt, spec, n, seed=0):
    q = random_configurations(spec, rt.config.side, n, seed=seed)
    T = random_poses(n, seed + 1)
    return q, world_targets(rt, q, T), T


def smooth_problem(rt, n=120, noise_mm=2.0, seed=0):
    """A smooth in-limit joint trajectory (30 fps), its fingertips (base frame) and noisy targets."""
    m = rt.model
    t = np.arange(n)[:, None] / 30.0
    rng = np.random.default_rng(seed)
    k = m.n_independent
    s = sum(np.sin(2 * np.pi * rng.uniform(0.1, 0.5, k) * t + rng.uniform(0, 6.3, k)) for _ in range(2)) / 2
    z = (m.lower_ind + m.upper_ind) / 2 + 0.4 * (m.upper_ind - m.lower_ind) * s
    q = m.mimic.expand(z)
    tips = m.fingertips(torch.as_tensor(q)).numpy()
    noisy = tips + np.random.default_rng(seed + 7).normal(0, noise_mm / 1000, tips.shape)
    return q, tips, noisy, np.broadcast_to(np.eye(4), (n, 4, 4)).copy()


# --- the per-frame solve ---------------------------------------------------------------------------
def test_exact_targets_are_reached(hand):
    rt = build(hand)
    _, tips, T = in_limit_problem(rt, hand, 40)
    res = rt.solve(tips, T)
    assert res.q.shape == (40, rt.model.n_joints) and res.residual.shape == (40, rt.n_tips)
    assert res.valid.all()
    assert np.nanmean(res.residual) * 1000 < 0.5, np.nanmean(res.residual) * 1000
    # the residual the solver reports is the distance our FK gives for the returned joints
    again = np.linalg.norm(world_targets(rt, res.q, T) - tips, axis=-1)
    np.testing.assert_allclose(res.residual, again, atol=1e-9)


def test_limits_hold_and_mimic_is_exact_even_for_unreachable_targets(hand):
    rt = build(hand)
    m = rt.model
    rng = np.random.default_rng(3)
    n = 30
    T = random_poses(n, 4)
    far = rng.normal(0, 1.0, (n, rt.n_tips, 3))  # metres away: unreachable
    _, near, _ = in_limit_problem(rt, hand, n, seed=5)
    for tips in (far, near + rng.normal(0, 0.03, near.shape)):
        for q_init in (None, np.tile(m.upper + 1.0, (n, 1))):  # also an out-of-limit initial guess
            res = rt.solve(tips, T, q_init=q_init)
            assert np.isfinite(res.q).all()
            assert (res.q >= m.lower - 1e-12).all() and (res.q <= m.upper + 1e-12).all()
            mimic_err = np.abs(res.q - m.mimic.expand(m.mimic.reduce(res.q))).max()
            assert mimic_err < 1e-9


def test_results_do_not_depend_on_batch_size_or_order(hand):
    rt = build(hand)
    _, tips, T = in_limit_problem(rt, hand, 24, seed=11)
    tips = tips + np.random.default_rng(0).normal(0, 0.004, tips.shape)  # noisy: not all frames exact
    full = rt.solve(tips, T)
    perm = np.random.default_rng(1).permutation(24)
    shuffled = rt.solve(tips[perm], T[perm])
    np.testing.assert_allclose(shuffled.q, full.q[perm], atol=1e-9)
    np.testing.assert_allclose(shuffled.residual, full.residual[perm], atol=1e-12)
    np.testing.assert_array_equal(shuffled.converged, full.converged[perm])
    sub = rt.solve(tips[5:9], T[5:9])
    np.testing.assert_allclose(sub.q, full.q[5:9], atol=1e-9)
    one = rt.solve(tips[17:18], T[17:18])
    np.testing.assert_allclose(one.q, full.q[17:18], atol=1e-9)


def test_nan_frames_are_data_not_crashes(example_spec):
    rt = build(example_spec)
    _, tips, T = in_limit_problem(rt, example_spec, 10, seed=2)
    clean = rt.solve(tips, T)
    bad_tips, bad_T = tips.copy(), T.copy()
    bad_tips[2, 1, 0] = np.nan
    bad_T[6, 0, 3] = np.inf
    res = rt.solve(bad_tips, bad_T)
    bad = np.zeros(10, bool)
    bad[[2, 6]] = True
    assert not res.converged[bad].any() and not res.valid[bad].any()
    assert np.isnan(res.q[bad]).all() and np.isnan(res.residual[bad]).all()
    np.testing.assert_allclose(res.q[~bad], clean.q[~bad], atol=1e-12)
    np.testing.assert_array_equal(res.converged[~bad], clean.converged[~bad])
    # the sequence pass too: NaN frames stay NaN and do not poison their neighbours
    from unidex_core.retarget import SequenceRetargeter

    seq = SequenceRetargeter(rt).process(bad_tips, bad_T)
    assert np.isnan(seq.q[bad]).all() and not seq.converged[bad].any()
    assert np.isfinite(seq.q[~bad]).all() and np.isfinite(seq.residual[~bad]).all()


@pytest.mark.parametrize(
    "tips_shape, T_shape, match",
    [
        ((4, 3), (4, 4, 4), "tips: expected shape"),
        ((4, 3, 2), (4, 4, 4), "tips: expected shape"),
        ((4, 4, 3), (4, 4, 4), "tips: expected shape"),  # 4 fingers for a 3-finger hand
        ((4, 3, 3), (4, 3, 4), "T_world_hand: expected shape"),
        ((4, 3, 3), (5, 4, 4), "T_world_hand: expected shape"),
    ],
)
def test_wrong_shapes_raise_input_error(example_spec, tips_shape, T_shape, match):
    from unidex_core.retarget import SequenceRetargeter, calibrate_offset

    rt = build(example_spec)
    tips, T = np.zeros(tips_shape), np.zeros(T_shape)
    with pytest.raises(InputError, match=match):
        rt.solve(tips, T)
    with pytest.raises(InputError, match=match):
        SequenceRetargeter(rt).process(tips, T)
    with pytest.raises(InputError, match=match):
        calibrate_offset(rt, tips, T)


def test_five_human_fingertips_select_the_hands_fingers(example_spec):
    rt = build(example_spec)
    _, tips, T = in_limit_problem(rt, example_spec, 6, seed=8)
    five = np.full((6, 5, 3), 9.0)  # ring and little are not used by the 3-finger hand
    five[:, :3] = tips  # example fingers: thumb, index, middle
    np.testing.assert_allclose(rt.solve(five, T).q, rt.solve(tips, T).q, atol=1e-12)


def test_offset_is_applied_between_wrist_and_base(example_spec):
    off = Offset(xyz=(0.02, -0.01, 0.03), rpy=(0.3, -0.2, 0.5))
    rt = build(example_spec, offset=off)
    q, tips, T = in_limit_problem(rt, example_spec, 20, seed=9)
    assert np.nanmean(rt.solve(tips, T).residual) * 1000 < 0.5
    # the same targets with the offset ignored land far off
    assert np.nanmean(build(example_spec).solve(tips, T).residual) * 1000 > 5.0


# --- sequences -------------------------------------------------------------------------------------
def test_sequence_pass_has_less_jitter_than_per_frame_solve(hand):
    from unidex_core.retarget import SequenceRetargeter

    rt = build(hand)
    q_gt, _, noisy, T = smooth_problem(rt, n=150)
    frame = rt.solve(noisy, T)
    seq = SequenceRetargeter(rt).process(noisy, T)
    jitter = lambda q: np.abs(np.diff(q, axis=0)).mean()  # noqa: E731
    assert jitter(seq.q) < jitter(frame.q), (jitter(seq.q), jitter(frame.q), jitter(q_gt))
    m = rt.model
    assert (seq.q >= m.lower - 1e-12).all() and (seq.q <= m.upper + 1e-12).all()
    # the sequence result still fits the targets about as well as the noise allows (2 mm per axis)
    assert np.nanmean(seq.residual) * 1000 < 4.0


def test_sequence_in_pieces_keeps_the_last_solution(example_spec):
    from unidex_core.retarget import SequenceRetargeter

    rt = build(example_spec)
    _, _, noisy, T = smooth_problem(rt, n=40)
    seq = SequenceRetargeter(rt)
    a = seq.process(noisy[:20], T[:20])
    assert seq.q_last is not None and np.allclose(seq.q_last, a.q[-1])
    b = seq.process(noisy[20:], T[20:])
    assert b.q.shape == (20, rt.model.n_joints) and np.isfinite(b.q).all()
    seq.reset()
    assert seq.q_last is None


def test_smoothing_option_reduces_jitter_and_respects_limits(example_spec):
    from unidex_core.retarget import SequenceRetargeter

    rt, rt_s = build(example_spec, smoothing_s=0.0), build(example_spec, smoothing_s=2 / 30)
    _, _, noisy, T = smooth_problem(rt, n=100, noise_mm=3.0)
    plain, smooth = SequenceRetargeter(rt).process(noisy, T), SequenceRetargeter(rt_s).process(noisy, T)
    jitter = lambda q: np.abs(np.diff(q, axis=0)).mean()  # noqa: E731
    assert jitter(smooth.q) < 0.7 * jitter(plain.q)
    m = rt.model
    assert (smooth.q >= m.lower - 1e-12).all() and (smooth.q <= m.upper + 1e-12).all()
    assert np.abs(smooth.q - m.mimic.expand(m.mimic.reduce(smooth.q))).max() < 1e-9


def _sampled_motion(rt, fps, seconds=2.0, hz=3.0):
    """One joint motion (3 Hz, mid-range) sampled at ``fps``: timestamps, joints and exact fingertips."""
    m = rt.model
    t = np.arange(int(round(seconds * fps))) / fps
    phase = np.linspace(0, 1.5, m.n_independent)
    z = (m.lower_ind + m.upper_ind) / 2 + 0.3 * (m.upper_ind - m.lower_ind) * np.sin(
        2 * np.pi * hz * t[:, None] + phase)
    q = m.mimic.expand(z)
    tips = m.fingertips(torch.as_tensor(q)).numpy()
    return t, q, tips, np.broadcast_to(np.eye(4), (len(t), 4, 4)).copy()


def test_smoothing_is_set_in_seconds_the_same_at_30_and_60_fps(example_spec):
    """The same motion at 30 and 60 fps: the smoothed joints agree at the common timestamps (frame-based
    smoothing, 2 frames at both rates, would smooth the 60 fps recording half as much in time)."""
    from unidex_core.retarget import RetargetConfig, SequenceRetargeter
    from unidex_core.retarget.config import DEFAULT_SMOOTHING_S

    assert RetargetConfig(hand=example_spec, side="right").smoothing_s == DEFAULT_SMOOTHING_S == 2 / 30
    # no pull toward the previous frame or the rest pose: the smoothing is all that acts in time
    rt = build(example_spec, w_prev=0.0, w_rest=0.0, max_iters=60)
    amp = 0.3 * (rt.model.upper_ind - rt.model.lower_ind)
    got = {}
    for fps in (30, 60):
        t, q_true, tips, T = _sampled_motion(rt, fps)
        by_fps = SequenceRetargeter(rt).process(tips, T, fps=fps).q
        by_time = SequenceRetargeter(rt).process(tips, T, timestamps_s=t + 100.0).q  # any clock origin
        np.testing.assert_allclose(by_time, by_fps, atol=1e-9)
        got[fps] = (t, q_true, rt.model.mimic.reduce(by_fps))
    t30, q30_true, z30 = got[30]
    t60, _, z60 = got[60]
    np.testing.assert_allclose(t60[::2], t30)
    interior = (t30 > 0.25) & (t30 < t30[-1] - 0.25)
    # compare on the joints the fingertips pin down: without smoothing the solve reproduces them at both
    # rates (the example hand's middle finger has a second solution the solver lands in at some frames)
    z30_true = rt.model.mimic.reduce(q30_true)
    raw = build(example_spec, w_prev=0.0, w_rest=0.0, max_iters=60, smoothing_s=0.0)
    tracked = np.ones(rt.model.n_independent, bool)
    for fps in (30, 60):
        t, q_true, tips, T = _sampled_motion(raw, fps)
        z_raw = raw.model.mimic.reduce(SequenceRetargeter(raw).process(tips, T, fps=fps).q)
        tracked &= (np.abs(z_raw - raw.model.mimic.reduce(q_true)).max(axis=0) / amp) < 0.02
    assert tracked.sum() >= 3, tracked
    # the smoothing acts: 3 Hz under a 2/30 s Gaussian keeps exp(-(2 pi 3 sigma)^2 / 2) = 45 % of the swing
    mid = (rt.model.lower_ind + rt.model.upper_ind) / 2
    gain = (np.abs(z30[interior] - mid).max(axis=0) / np.abs(z30_true[interior] - mid).max(axis=0))[tracked]
    np.testing.assert_allclose(gain, 0.455, atol=0.02)
    # and the same in time at both rates: within 2 % of the swing at every common timestamp
    diff = (np.abs(z60[::2] - z30) / amp)[:, tracked]
    assert diff[interior].max() < 0.02, diff[interior].max()
    # near the end the 60 fps clip has samples 1/60 s further on than the 30 fps one: a little more apart
    assert diff.max() < 0.1, diff.max()
    # what frame-based smoothing did: 2 frames at 60 fps is half the time, a clearly different result
    with pytest.warns(DeprecationWarning, match="smoothing_s"):
        rt_frames = build(example_spec, w_prev=0.0, w_rest=0.0, max_iters=60, smoothing=2.0)
    t, _, tips, T = _sampled_motion(rt_frames, 60)
    z60_frames = rt.model.mimic.reduce(SequenceRetargeter(rt_frames).process(tips, T, fps=60).q)
    assert (np.abs(z60_frames[::2] - z30) / amp)[:, tracked][interior].max() > 0.2


def test_smoothing_follows_uneven_timestamps(example_spec):
    """Frames with a gap: the kernel is in time, so it does not reach across the gap as frames would."""
    from unidex_core.retarget import SequenceRetargeter
    from unidex_core.retarget.sequence import gaussian_smooth, gaussian_smooth_time

    x = np.r_[np.zeros(20), np.ones(20)][:, None]
    t = np.r_[np.arange(20), 40 + np.arange(20)] / 30.0  # a 0.7 s gap between the two halves
    even = gaussian_smooth(x, 2.0)
    timed = gaussian_smooth_time(x, t, 2 / 30)
    assert np.abs(even[17:23] - x[17:23]).max() > 0.1  # frame-based: blurred across the gap
    np.testing.assert_allclose(timed, x, atol=1e-12)  # in time: 0.7 s is over 10 sigma
    np.testing.assert_allclose(gaussian_smooth_time(x, np.arange(40) / 30.0, 2 / 30), even, atol=1e-12)
    rt = build(example_spec)
    _, _, tips, T = _sampled_motion(rt, 30, seconds=0.5)
    with pytest.raises(InputError, match="strictly increasing"):
        SequenceRetargeter(rt).process(tips, T, timestamps_s=np.zeros(len(tips)))


# --- calibration -----------------------------------------------------------------------------------
def test_calibration_recovers_a_known_offset(example_spec):
    from unidex_core.retarget import calibrate_offset

    true = Offset(xyz=(0.015, -0.01, 0.02), rpy=(0.2, -0.1, 0.3))
    rt_true = build(example_spec, offset=true)
    q, tips, T = in_limit_problem(rt_true, example_spec, 60, seed=21)
    tips = tips + np.random.default_rng(2).normal(0, 0.0005, tips.shape)
    # start 2 cm and 15 degrees away
    axis = np.array([1.0, 2.0, -1.0]) / np.sqrt(6)
    R_true = transform_from_xyz_rpy(true.xyz, true.rpy)[:3, :3]
    R_start = R_true @ _axis_angle(axis, np.deg2rad(15))
    from unidex_core.geometry import rpy_from_rotation

    start = Offset(xyz=tuple(np.array(true.xyz) + 0.02 * np.array([0.6, -0.8, 0.0])),
                   rpy=tuple(rpy_from_rotation(R_start)))
    rt = build(example_spec, offset=start)
    res = calibrate_offset(rt, tips, T, initial=start)
    got = transform_from_xyz_rpy(res.offset.xyz, res.offset.rpy)
    assert np.linalg.norm(got[:3, 3] - np.array(true.xyz)) < 0.003
    assert np.rad2deg(rotation_angle(got[:3, :3], R_true)) < 2.0
    assert res.residual_after_mm < res.residual_before_mm
    assert res.residual_after_mm < 1.5 and res.residual_before_mm > 5.0
    assert res.n_frames == 60 and res.initial == start


def _axis_angle(axis, angle):
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_calibration_needs_a_finite_frame(example_spec):
    from unidex_core.retarget import calibrate_offset

    rt = build(example_spec)
    with pytest.raises(InputError, match="at least one frame"):
        calibrate_offset(rt, np.full((3, 3, 3), np.nan), np.broadcast_to(np.eye(4), (3, 4, 4)))


# --- the CLI ---------------------------------------------------------------------------------------
@pytest.fixture
def cli_hand(unidex_registry, example_plugin, example_spec):
    """The example hand registered as a plugin, and a keypoint file of 12 in-limit frames."""
    unidex_registry(example_plugin)
    return example_spec


def write_keypoints(path, spec, n=12, offset=None, **extra):
    """A smooth in-limit trajectory seen through moving wrist poses (exact fingertips, 5-finger layout)."""
    rt = build(spec, offset=offset or Offset())
    q, _, _, _ = smooth_problem(rt, n=n)
    T = random_poses(n, 32)
    tips = world_targets(rt, q, T)
    five = np.zeros((n, 5, 3))
    five[:, :3] = tips
    arrays = {"tips": five, "T_world_hand": T}
    arrays.update(extra)
    np.savez(path, **{k: v for k, v in arrays.items() if v is not None})
    return path


def invoke(*args):
    from click.testing import CliRunner

    from unidex_core.cli import cli

    return CliRunner().invoke(cli, list(args), catch_exceptions=True)


def test_cli_retarget_writes_the_output_arrays(cli_hand, tmp_path):
    inp = write_keypoints(tmp_path / "in.npz", cli_hand)
    out = tmp_path / "sub" / "out.npz"
    res = invoke("retarget", "--hand", "example", "--side", "right", "--keypoints", str(inp), "--out", str(out))
    assert res.exit_code == 0, res.output
    assert "wrote" in res.output and "12 frames" in res.output
    data = np.load(out)
    assert data["q"].shape == (12, 6) and data["residual_mm"].shape == (12, 3)
    assert data["converged"].shape == (12,) and data["converged"].dtype == bool
    assert list(data["joint_names"]) == list(cli_hand.actuated_joints("right"))
    np.testing.assert_allclose(data["offset"], np.zeros(6))
    assert np.nanmean(data["residual_mm"]) < 0.5


def test_cli_retarget_offset_source_and_calibrate(cli_hand, tmp_path):
    off = (0.01, 0.0, 0.0, 0.0, 0.0, 1.5708)  # the example hand's declared hot3d offset
    inp = write_keypoints(tmp_path / "in.npz", cli_hand, n=30, offset=Offset.from_vector(off))
    out = tmp_path / "out.npz"
    res = invoke("retarget", "--hand", "example", "--side", "right", "--keypoints", str(inp), "--out", str(out),
                 "--offset", *map(str, off))
    assert res.exit_code == 0, res.output
    np.testing.assert_allclose(np.load(out)["offset"], off)
    assert np.nanmean(np.load(out)["residual_mm"]) < 0.5
    res = invoke("retarget", "--hand", "example", "--side", "right", "--keypoints", str(inp), "--out", str(out),
                 "--source", "hot3d", "--json")
    assert res.exit_code == 0, res.output
    np.testing.assert_allclose(np.load(out)["offset"], off)
    res = invoke("retarget", "--hand", "example", "--side", "right", "--keypoints", str(inp), "--out", str(out),
                 "--calibrate")
    assert res.exit_code == 0, res.output
    assert "calibrated offset" in res.output
    assert np.abs(np.load(out)["offset"]).max() > 0  # moved away from the zero default


@pytest.mark.parametrize(
    "case, expect",
    [
        ("missing", "missing array 'T_world_hand'"),
        ("shape", "field 'tips' has shape (12, 5, 2)"),
        ("T_shape", "field 'T_world_hand' has shape (11, 4, 4)"),
        ("hand", "Unknown hand 'exampel'"),
        ("not_npz", "cannot read as .npz"),
    ],
)
def test_cli_retarget_bad_input_is_one_line(cli_hand, tmp_path, case, expect):
    inp = tmp_path / "in.npz"
    hand = "example"
    if case == "missing":
        np.savez(inp, tips=np.zeros((12, 5, 3)))
    elif case == "shape":
        np.savez(inp, tips=np.zeros((12, 5, 2)), T_world_hand=np.zeros((12, 4, 4)))
    elif case == "T_shape":
        np.savez(inp, tips=np.zeros((12, 5, 3)), T_world_hand=np.zeros((11, 4, 4)))
    elif case == "not_npz":
        inp.write_text("not an npz")
    else:
        write_keypoints(inp, cli_hand)
        hand = "exampel"
    out = tmp_path / "out.npz"
    res = invoke("retarget", "--hand", hand, "--side", "right", "--keypoints", str(inp), "--out", str(out))
    assert res.exit_code != 0
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert expect in lines[0]
    if case == "hand":
        assert "did you mean 'example'" in lines[0]
    assert not out.exists()


def test_cli_retarget_nan_frames_are_marked(cli_hand, tmp_path):
    inp = tmp_path / "in.npz"
    write_keypoints(inp, cli_hand)
    data = dict(np.load(inp))
    data["tips"][3] = np.nan
    np.savez(inp, **data)
    out = tmp_path / "out.npz"
    res = invoke("retarget", "--hand", "example", "--side", "right", "--keypoints", str(inp), "--out", str(out))
    assert res.exit_code == 0, res.output
    got = np.load(out)
    assert not got["converged"][3] and np.isnan(got["q"][3]).all()
    assert np.isfinite(np.delete(got["q"], 3, axis=0)).all()


@pytest.mark.parametrize("name", ["leap", "wuji"])
def test_multi_start_reaches_reachable_targets_where_the_rest_start_stalls(name):
    """Targets are the fingertips of uniform in-limit configurations, so each is reachable exactly (the reference);
    from the rest pose alone the IK stalls in local minima on these many-joint fingers, the 4-start default does not."""
    from unidex_core import registry

    reg = registry.build_registry(discover=True)
    if name not in reg.hands.names():
        pytest.skip(f"the {name} hand plugin is not installed")
    spec = reg.hands.get(name)
    rt = build(spec)
    assert rt.config.n_starts == 4
    q = random_configurations(spec, "right", 100, seed=0)
    y = rt.model.fingertips(torch.as_tensor(q)).numpy()
    one = rt.solve_base(y, n_starts=1).residual_mm
    res = rt.solve_base(y)
    assert one.mean() > 2.0 and (one > 1).mean() > 0.1  # the local minima exist (measured 17 / 2.4 mm mean)
    assert res.residual_mm.mean() < 0.5 and (res.residual_mm > 1).mean() < 0.02, res.residual_mm.mean()
    lo, hi = rt.model.lower_ind, rt.model.upper_ind
    z = rt.model.mimic.reduce(res.q)
    assert (z >= lo - 1e-12).all() and (z <= hi + 1e-12).all()
    # every frame is its own problem: a frame solved alone gives the same joints as in the batch
    for i in (0, 99):
        np.testing.assert_allclose(rt.solve_base(y[i:i + 1]).q[0], res.q[i], atol=1e-9)
    # the seeds: rest pose first, mid-range second, all inside the limits
    s = rt.start_poses(6)
    np.testing.assert_allclose(s[0], rt.z_rest)
    np.testing.assert_allclose(s[1], (lo + hi) / 2)
    assert (s >= lo).all() and (s <= hi).all() and len(np.unique(s.round(9), axis=0)) == 6
