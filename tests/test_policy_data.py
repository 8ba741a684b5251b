"""Policy data path: chunk math, world-frame actions, windows vs the real LeRobot, batches, sampling, schedules.

Every expectation is computed independently of the code under test: rotation matrices and inverses written
out in numpy, index arithmetic by hand, the real ``lerobot`` 0.6 ``LeRobotDataset`` for windows and batches,
URDF limits for the normaliser and ``sum(p.numel())`` of the built models for parameter counts.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from unidex_core.errors import InputError
from unidex_core.policy.batch import CHUNK_CAMERA, ChunkSpec, TorchNormalizer, prepare_batch, prepare_observation
from unidex_core.policy.chunks import absolute_chunk, chunk_in_current_camera, relative_chunk
from unidex_core.policy.data import DatasetView, Mixture, WindowDataset, collate, split_episodes
from unidex_core.policy.schedule import lr_multiplier, resolve_steps

sys.path.insert(0, str(Path(__file__).resolve().parent))
from policy_support import write_policy_dataset  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
IDENTITY9 = np.array([1, 0, 0, 0, 1, 0, 0, 0, 0], float)
LENGTHS = (40, 35)  # episode 0 = frames 0..39, episode 1 = frames 40..74
FPS = 30


# --- hand-written geometry (the reference; nothing from unidex) --------------------------------------------------
def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def T(R, t):
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, t
    return M


def inv(M):
    R, t = M[:3, :3], M[:3, 3]
    return T(R.T, -R.T @ t)


def p9(M):
    """First rotation column, second rotation column, translation."""
    return np.concatenate([M[:3, 0], M[:3, 1], M[:3, 3]])


def wrists(vec, side):
    return vec[..., slice(0, 9) if side == "right" else slice(9, 18)]


# --- fixtures ----------------------------------------------------------------------------------------------------
@pytest.fixture
def hands(unidex_registry):
    """The installed hands and policies (discovery is blocked in the suite unless asked for)."""
    return unidex_registry(discover=True)


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """Two 2-episode UniDex datasets (inspire, leap; moving camera) written by the real writer."""
    from unidex_core import registry

    reg = registry.build_registry(discover=True)
    root = tmp_path_factory.mktemp("policy_data")
    out = {}
    for i, hand in enumerate(("inspire", "leap")):
        spec = reg.hands.get(hand)
        tasks = [f"Use {hand} hands to grab the mug.", f"Use {hand} hands to pour the water."]
        out[hand] = write_policy_dataset(root / hand, spec, lengths=LENGTHS, points=16, fps=FPS, seed=10 * i,
                                         tasks=tasks)
    return out


@pytest.fixture(scope="module")
def lerobot_cls():
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as exc:  # pragma: no cover - lerobot is part of the dev environment
        pytest.skip(f"lerobot not importable: {exc}")
    return LeRobotDataset


@pytest.fixture(scope="module")
def normalizer():
    from unidex_core import faas, registry

    reg = registry.build_registry(discover=True)
    return TorchNormalizer(faas.Normalizer.from_hands([reg.hands.get(n) for n in reg.hands.names()]))


# === 1. chunk math ===============================================================================================
def _scene():
    """Two batch items; per item a camera, a current wrist per side (in that camera) and 3 future world wrists."""
    cams = [T(ry(0.3) @ rx(-0.2), [0.1, -0.2, 0.05]), T(rz(1.1) @ ry(-0.7), [-0.4, 0.3, 1.2])]
    cur = {"right": [T(rz(0.4) @ rx(-0.2), [0.02, 0.1, 0.5]), T(rx(0.9), [-0.1, 0.0, 0.4])],
           "left": [T(ry(-0.5), [0.2, -0.1, 0.6]), T(rz(-2.0) @ rx(0.3), [0.0, 0.2, 0.3])]}
    fut = {side: [[T(rz(0.2 * k + 0.1 * b + s) @ ry(0.15 * k), [0.1 * k + b, -0.05 * k, 0.4 + s])
                   for k in range(3)] for b in range(2)] for s, side in zip((0.0, 0.5), ("right", "left"), strict=True)}
    chunk_cams = [[T(ry(0.3 + 0.1 * (k + 1)) @ rx(-0.2 * b), [0.1 + 0.02 * k, -0.2, 0.05 * b]) for k in range(3)]
                  for b in range(2)]
    rng = np.random.default_rng(0)
    state = np.zeros((2, 82))
    action = np.zeros((2, 3, 82))
    state[:, 18:] = rng.uniform(-1, 1, (2, 64))
    action[:, :, 18:] = rng.uniform(-1, 1, (2, 3, 64))
    for side, sl in (("right", slice(0, 9)), ("left", slice(9, 18))):
        for b in range(2):
            state[b, sl] = p9(cur[side][b])
            for k in range(3):
                action[b, k, sl] = p9(fut[side][b][k])
    cam9 = np.stack([p9(c) for c in cams])
    chunk_cam9 = np.stack([[p9(c) for c in row] for row in chunk_cams])
    return dict(cams=cams, cur=cur, fut=fut, chunk_cams=chunk_cams, state=state, action=action, cam9=cam9,
                chunk_cam9=chunk_cam9)


def _t(x):
    return torch.as_tensor(x, dtype=torch.float64)


def test_chunk_in_current_camera_and_relative_against_hand_computed_matrices():
    s = _scene()
    cam_chunk = chunk_in_current_camera(_t(s["action"]), _t(s["cam9"]), "camera").numpy()
    rel = relative_chunk(_t(cam_chunk), _t(s["state"])).numpy()
    for side in ("right", "left"):
        for b in range(2):
            for k in range(3):
                want_cam = inv(s["cams"][b]) @ s["fut"][side][b][k]
                want_rel = inv(s["cur"][side][b]) @ want_cam
                np.testing.assert_allclose(wrists(cam_chunk[b, k], side), p9(want_cam), atol=1e-10)
                np.testing.assert_allclose(wrists(rel[b, k], side), p9(want_rel), atol=1e-10)
    # joint slots stay absolute, untouched by either step
    np.testing.assert_array_equal(cam_chunk[..., 18:], s["action"][..., 18:])
    np.testing.assert_array_equal(rel[..., 18:], s["action"][..., 18:])


def test_official_chunk_frame_uses_each_steps_own_camera():
    s = _scene()
    out = chunk_in_current_camera(_t(s["action"]), _t(s["cam9"]), "official", _t(s["chunk_cam9"])).numpy()
    for side in ("right", "left"):
        for b in range(2):
            for k in range(3):
                want = inv(s["chunk_cams"][b][k]) @ s["fut"][side][b][k]
                np.testing.assert_allclose(wrists(out[b, k], side), p9(want), atol=1e-10)
    with pytest.raises(ValueError, match=r"chunk\.T_world_camera"):
        chunk_in_current_camera(_t(s["action"]), _t(s["cam9"]), "official")
    with pytest.raises(ValueError, match="camera, official"):
        chunk_in_current_camera(_t(s["action"]), _t(s["cam9"]), "robot")


def test_absolute_chunk_inverts_relative_chunk():
    s = _scene()
    cam_chunk = chunk_in_current_camera(_t(s["action"]), _t(s["cam9"])).double()
    back = absolute_chunk(relative_chunk(cam_chunk, _t(s["state"])), _t(s["state"]))
    np.testing.assert_allclose(back.numpy(), cam_chunk.numpy(), atol=1e-10)


def test_moving_camera_static_hand_gives_identity_motion_only_in_the_camera_convention():
    """Head moves, hand fixed in the world: the camera-convention relative chunk is the identity motion."""
    H = 5
    W = T(rz(0.7) @ rx(0.4), [0.3, -0.1, 0.6])  # the hand, fixed in the world
    C = [T(ry(0.12 * k) @ rx(-0.05 * k), [0.04 * k, 0.01 * k, -0.02 * k]) for k in range(H + 1)]  # head motion
    state = np.zeros((1, 82))
    state[0, :9] = p9(inv(C[0]) @ W)  # the current wrist in the current camera
    state[0, 9:18] = IDENTITY9
    action = np.zeros((1, H, 82))
    action[0, :, :9] = p9(W)  # every future world wrist is the same
    action[0, :, 9:18] = IDENTITY9
    raw = {"observation.state": _t(state).float(), "observation.faas_mask": torch.ones(1, 82, dtype=torch.bool),
           "observation.T_world_camera": _t(p9(C[0])[None]).float(), "action": _t(action).float(),
           CHUNK_CAMERA: _t(np.stack([p9(C[k + 1]) for k in range(H)])[None]).float()}
    rel_cam = relative_chunk(chunk_in_current_camera(raw["action"], raw["observation.T_world_camera"]),
                             raw["observation.state"])
    np.testing.assert_allclose(rel_cam[0, :, :9].numpy(), np.tile(IDENTITY9, (H, 1)), atol=1e-5)
    rel_off = relative_chunk(chunk_in_current_camera(raw["action"], raw["observation.T_world_camera"], "official",
                                                     raw[CHUNK_CAMERA]), raw["observation.state"])
    # the official convention sees the head motion: inv(inv(C0) W) inv(C_{k+1}) W, by hand
    for k in range(H):
        want = inv(inv(C[0]) @ W) @ inv(C[k + 1]) @ W
        np.testing.assert_allclose(rel_off[0, k, :9].numpy(), p9(want), atol=1e-5)
    assert np.abs(rel_off[0, -1, :9].numpy() - IDENTITY9).max() > 0.1
    # the same through prepare_batch (unnormalised chunk_abs equals the current wrist at every step)
    norm = TorchNormalizer(_flat_normalizer())
    out = prepare_batch(raw, norm, ChunkSpec(horizon=H, frame="camera"))
    np.testing.assert_allclose(out["chunk_abs"][0, :, :9].numpy(), np.tile(state[0, :9], (H, 1)), atol=1e-5)
    np.testing.assert_allclose(out["actions"][0, :, :9].numpy(), np.tile(IDENTITY9, (H, 1)), atol=1e-5)


def _flat_normalizer():
    from unidex_core import faas

    return faas.Normalizer(np.full(82, -1.0), np.full(82, 1.0))


# === 2. world_actions ============================================================================================
def test_world_actions_next_frame_hold_first_valid_and_absent_side():
    from unidex_core.pipeline.episode import world_actions

    n = 6
    rng = np.random.default_rng(3)
    cams = np.stack([T(ry(0.1 * t) @ rz(-0.05 * t), [0.02 * t, -0.01 * t, 0.03]) for t in range(n)])
    cw = {side: [T(rz(0.3 * t + o) @ rx(0.2 * t), [0.05 * t + o, 0.1, 0.4]) for t in range(n)]
          for side, o in (("right", 0.0), ("left", 0.7))}
    valid = {"right": np.array([0, 0, 1, 0, 1, 1], bool), "left": np.array([1, 1, 0, 0, 0, 0], bool)}
    state = np.zeros((n, 82))
    state[:, :9] = IDENTITY9
    state[:, 9:18] = IDENTITY9
    for side, wsl, jsl in (("right", slice(0, 9), slice(18, 50)), ("left", slice(9, 18), slice(50, 82))):
        for t in range(n):
            if valid[side][t]:
                state[t, wsl] = p9(cw[side][t])
                state[t, jsl] = rng.uniform(-1, 1, 32)
    # which frame's state action[t] holds, worked out by hand:
    #  right valid at 2, 4, 5: t=0 (next 1 absent, nothing before) -> first valid 2; t=1 -> 2; t=2 (next 3 absent)
    #  holds 2; t=3 -> 4; t=4 -> 5; t=5 (last frame) -> 5.   left valid at 0, 1: t=0 -> 1, afterwards hold 1.
    src = {"right": [2, 2, 2, 4, 5, 5], "left": [1, 1, 1, 1, 1, 1]}
    act = world_actions(state, cams, valid)
    assert act.shape == (n, 82)
    for side, wsl, jsl in (("right", slice(0, 9), slice(18, 50)), ("left", slice(9, 18), slice(50, 82))):
        for t in range(n):
            s = src[side][t]
            np.testing.assert_allclose(act[t, wsl], p9(cams[s] @ cw[side][s]), atol=1e-12)  # T_world_wrist
            np.testing.assert_array_equal(act[t, jsl], state[s, jsl])
    # a side absent in the whole clip keeps the identity wrist and zero joints
    state[:, 9:18], state[:, 50:82] = IDENTITY9, 0.0  # as the pipeline writes a side seen in no frame
    act = world_actions(state, cams, {"right": valid["right"], "left": np.zeros(n, bool)})
    np.testing.assert_array_equal(act[:, 9:18], np.tile(IDENTITY9, (n, 1)))
    np.testing.assert_array_equal(act[:, 50:82], 0.0)
    np.testing.assert_allclose(act[0, :9], p9(cams[2] @ cw["right"][2]), atol=1e-12)
    # a side missing from ``valid`` is left as in the state, too
    act = world_actions(state, cams, {"right": valid["right"]})
    np.testing.assert_array_equal(act[:, 9:18], state[:, 9:18])
    np.testing.assert_array_equal(act[:, 50:82], state[:, 50:82])
    assert world_actions(np.zeros((0, 82)), np.zeros((0, 4, 4)), {"right": np.zeros(0, bool)}).shape == (0, 82)


# === 3. windows and batches vs the real LeRobot ==================================================================
KEYS = ("observation.state", "observation.faas_mask", "observation.T_world_camera", "observation.pointcloud",
        "action", "action_is_pad")


def _lerobot(cls, root, spec):
    return cls(repo_id="local/x", root=root,
               delta_timestamps={"action": [d / FPS for d in spec.action_delta_indices()]})


@pytest.mark.lerobot
@pytest.mark.parametrize("hand,stride", [("inspire", 1), ("inspire", 3), ("leap", 3)])
def test_window_dataset_equals_lerobot_for_every_frame(datasets, lerobot_cls, hand, stride):
    spec = ChunkSpec(horizon=30, stride=stride)
    # the delta indices themselves: action[t + d] holds frame t + d + 1, so the chunk's frames are t + s .. t + 30 s
    assert spec.action_delta_indices() == [k * stride - 1 for k in range(1, 31)]
    root = datasets[hand]
    ours = WindowDataset(DatasetView(root), spec)
    theirs = _lerobot(lerobot_cls, root, spec)
    assert len(ours) == len(theirs) == sum(LENGTHS)
    padded = 0
    for i in range(len(ours)):
        a, b = ours[i], theirs[i]
        for k in KEYS:
            x, y = np.asarray(a[k]), b[k].numpy()
            assert x.shape == y.shape and x.dtype == y.dtype, (hand, i, k, x.shape, y.shape, x.dtype, y.dtype)
            np.testing.assert_array_equal(x, y, err_msg=f"{hand} frame {i} {k}")
        assert a["task"] == b["task"]
        assert a["episode_index"] == int(b["episode_index"])
        padded += int(np.asarray(a["action_is_pad"]).sum())
    # hand count of padded steps: at frame t of an episode of n frames, step k pads when t + k*s - 1 >= n
    want = sum(sum(1 for t in range(n) for k in range(1, 31) if t + k * stride - 1 >= n) for n in LENGTHS)
    assert padded == want
    assert ours[0]["task"] != ours[LENGTHS[0]]["task"]  # per-episode tasks are exercised
    if stride == 3:  # the official convention's camera window: frame t + k s of each step, clamped to the episode
        cams = np.stack([theirs[j]["observation.T_world_camera"].numpy() for j in range(len(theirs))])
        official = WindowDataset(DatasetView(root), ChunkSpec(horizon=30, stride=3, frame="official"),
                                 with_points=False)
        starts = np.cumsum((0,) + LENGTHS)
        for i in range(len(official)):
            e = int(i >= LENGTHS[0])
            frames = [min(max(i + k * 3, starts[e]), starts[e + 1] - 1) for k in range(1, 31)]
            np.testing.assert_array_equal(official[i][CHUNK_CAMERA], cams[frames])


@pytest.mark.lerobot
def test_unidex_and_lerobot_batches_are_identical(datasets, lerobot_cls, normalizer):
    """``unidex train`` (WindowDataset + collate) and ``lerobot-train`` (DataLoader) feed the same prepared batch."""
    idx = [0, 5, 38, 39, 40, 61, 74]  # episode starts/ends: padded windows in both episodes
    for stride in (1, 3):
        spec = ChunkSpec(horizon=30, stride=stride)
        root = datasets["inspire"]
        ours = prepare_batch(collate([WindowDataset(DatasetView(root), spec)[i] for i in idx]), normalizer, spec)
        loader = torch.utils.data.DataLoader(torch.utils.data.Subset(_lerobot(lerobot_cls, root, spec), idx),
                                             batch_size=len(idx), shuffle=False)
        theirs = prepare_batch(next(iter(loader)), normalizer, spec)
        assert set(ours) == set(theirs)
        for k, v in ours.items():
            if isinstance(v, torch.Tensor):
                assert v.dtype == theirs[k].dtype and v.shape == theirs[k].shape, k
                torch.testing.assert_close(v, theirs[k], rtol=0, atol=0, msg=k)
            else:
                assert v == theirs[k], k
        assert ours["action_is_pad"].any() and (~ours["action_is_pad"]).any()
        assert ours["points"].shape == (len(idx), 16, 6)


# === 4. prepare_batch ============================================================================================
def _slot_ranges_from_urdf(reg):
    """Per joint slot (min, max) of ``scale * limit + offset`` over every hand and side, from the URDF limits."""
    lo, hi = np.full(32, np.inf), np.full(32, -np.inf)
    for name in reg.hands.names():
        spec = reg.hands.get(name)
        for side in spec.sides:
            limits = spec.urdf_info(side).limits()
            for joint, m in spec.side(side).faas.items():
                if joint not in limits:
                    continue
                for v in limits[joint]:
                    x = m.scale * v + m.offset
                    lo[m.slot], hi[m.slot] = min(lo[m.slot], x), max(hi[m.slot], x)
    return lo, hi


def test_prepare_batch_mask_normalisation_and_wrist_identity(hands):
    from unidex_core.policy.train import make_normalizer

    tnorm = TorchNormalizer(make_normalizer())
    B, H = 2, 4
    rng = np.random.default_rng(5)
    state = np.zeros((B, 82))
    state[:, :9] = IDENTITY9
    state[:, 9:18] = IDENTITY9
    state[0, :9] = p9(T(rz(0.3), [0.1, 0.2, 0.3]))
    state[:, 18:] = rng.uniform(-1.2, 1.2, (B, 64))
    mask = np.zeros((B, 82), bool)
    mask[0, :9] = True
    mask[0, 18:40] = True  # item 0: right hand present (some slots); item 1: no hand at this frame
    pad = np.array([[0, 0, 1, 1], [0, 1, 1, 1]], bool)
    action = np.zeros((B, H, 82))
    action[:, :, :18] = np.tile(IDENTITY9, 2)
    for k in range(H):
        action[0, k, :9] = p9(T(rz(0.3 + 0.1 * k), [0.1, 0.2 + 0.01 * k, 0.3]))
    action[:, :, 18:] = rng.uniform(-1.2, 1.2, (B, H, 64))
    raw = {"observation.state": _t(state).float(), "observation.faas_mask": torch.as_tensor(mask),
           "observation.T_world_camera": _t(np.tile(IDENTITY9, (B, 1))).float(), "action": _t(action).float(),
           "action_is_pad": torch.as_tensor(pad), "task": ["a", "b"],
           "observation.pointcloud": torch.rand(B, 8, 6)}
    out = prepare_batch(raw, tnorm, ChunkSpec(horizon=H))
    am = out["action_mask"].numpy()
    assert am.shape == (B, H, 82)
    for b in range(B):
        for k in range(H):
            np.testing.assert_array_equal(am[b, k], mask[b] if not pad[b, k] else np.zeros(82, bool))
    assert not am[1].any() and am[0, :2].sum() == 2 * (9 + 22)
    assert prepare_batch(raw, tnorm, ChunkSpec(horizon=H, mask_loss=False))["action_mask"] is None
    assert out["prompts"] == ["a", "b"]
    # one task string (a single observation at inference) is the prompt of every row, not split into characters
    assert prepare_batch({**raw, "task": "grab"}, tnorm, ChunkSpec(horizon=H))["prompts"] == ["grab", "grab"]
    assert prepare_observation({**raw, "task": "grab"}, tnorm)["prompts"] == ["grab", "grab"]
    torch.testing.assert_close(out["points"], raw["observation.pointcloud"])
    # joint slots: 2 (x - mid) / (max - min) with the registered hands' URDF ranges; unused slots map to 0
    lo, hi = _slot_ranges_from_urdf(hands)
    used = np.isfinite(lo) & (hi - lo > 1e-6)
    assert used.sum() >= 20
    lo, hi = np.where(used, lo, 0.0), np.where(used, hi, 1.0)
    mid, span = (lo + hi) / 2, hi - lo
    for sl in (slice(18, 50), slice(50, 82)):
        want_s = np.where(used, 2 * (state[:, sl].astype(np.float32) - mid) / span, 0.0)
        want_a = np.where(used, 2 * (action[..., sl].astype(np.float32) - mid) / span, 0.0)
        np.testing.assert_allclose(out["state"][:, sl].numpy(), want_s, atol=1e-5)
        np.testing.assert_allclose(out["actions"][..., sl].numpy(), want_a, atol=1e-5)
    # wrist dims: the normaliser is the identity; the action wrists are the hand-computed relative motion
    np.testing.assert_allclose(out["state"][:, :18].numpy(), state[:, :18], atol=1e-6)
    S = T(rz(0.3), [0.1, 0.2, 0.3])
    for k in range(H):
        want = inv(S) @ T(rz(0.3 + 0.1 * k), [0.1, 0.2 + 0.01 * k, 0.3])
        np.testing.assert_allclose(out["actions"][0, k, :9].numpy(), p9(want), atol=1e-6)
        np.testing.assert_allclose(out["actions"][1, k, :18].numpy(), np.tile(IDENTITY9, 2), atol=1e-6)


# === 5. Mixture and split_episodes ===============================================================================
def _windows(datasets):
    return [WindowDataset(DatasetView(datasets[h]), ChunkSpec(horizon=4), with_points=False)
            for h in ("inspire", "leap")]


def test_mixture_is_deterministic_weighted_and_uses_training_episodes_only(datasets):
    ws = _windows(datasets)
    train, held, _ = split_episodes(2, 0.5, seed=0)
    assert len(train) == 1 and len(held) == 1
    ep_frames = [set(range(0, LENGTHS[0])), set(range(LENGTHS[0], sum(LENGTHS)))]  # by hand
    allowed = ep_frames[train[0]]
    frames = [ws[0].view.frames_of(train), ws[1].view.frames_of(train)]
    assert set(frames[0].tolist()) == allowed
    mix = Mixture(ws, frames, weights=[3.0, 1.0], seed=7)
    assert mix.indices(11, 32) == Mixture(ws, frames, weights=[3.0, 1.0], seed=7).indices(11, 32)
    assert mix.indices(11, 32) != mix.indices(12, 32)
    assert mix.indices(11, 32) != Mixture(ws, frames, weights=[3.0, 1.0], seed=8).indices(11, 32)
    draws = [p for step in range(100) for p in mix.indices(step, 40)]
    assert len(draws) == 4000
    share = sum(d == 0 for d, _ in draws) / len(draws)
    assert abs(share - 0.75) < 0.03, share
    assert all(i in allowed for _, i in draws)
    batch = mix.batch(3, 5)
    assert batch["action"].shape == (5, 4, 82)
    assert set(batch["episode_index"].tolist()) == {train[0]}
    with pytest.raises(InputError, match="--weight"):
        Mixture(ws, frames, weights=[1.0], seed=0)
    with pytest.raises(InputError, match="--weight"):
        Mixture(ws, frames, weights=[1.0, -1.0], seed=0)


def test_split_episodes():
    train, held, note = split_episodes(1, 0.1, seed=0)
    assert (train, held) == ([0], []) and "nothing held out" in note
    for n in range(2, 12):
        for frac in (0.01, 0.1, 0.5, 0.99):
            train, held, note = split_episodes(n, frac, seed=n)
            assert held and train and sorted(train + held) == list(range(n))
            assert split_episodes(n, frac, seed=n) == (train, held, note)
            assert str(len(held)) in note
    assert split_episodes(10, 0.1, seed=0)[1] == split_episodes(10, 0.1, seed=0)[1]
    assert len({tuple(split_episodes(20, 0.2, seed=s)[1]) for s in range(5)}) > 1  # the seed matters
    assert split_episodes(10, 0.3, seed=1)[1].__len__() == 3  # ceil(0.3 * 10)


# === 6. schedules ================================================================================================
def test_lr_multiplier_warmup_cosine_and_constant():
    r = 0.1
    assert [lr_multiplier(s, "cosine", 10, 110, r) for s in (0, 4, 9)] == pytest.approx([0.1, 0.5, 1.0])
    assert lr_multiplier(10, "cosine", 10, 110, r) == pytest.approx(1.0)
    assert lr_multiplier(60, "cosine", 10, 110, r) == pytest.approx((1 + r) / 2)
    assert lr_multiplier(35, "cosine", 10, 110, r) == pytest.approx(r + (1 - r) * 0.5 * (1 + np.cos(np.pi / 4)))
    assert lr_multiplier(110, "cosine", 10, 110, r) == pytest.approx(r)
    assert lr_multiplier(500, "cosine", 10, 110, r) == pytest.approx(r)
    assert all(lr_multiplier(s, "constant", 0, 0, 1.0) == 1.0 for s in range(0, 1000, 37))
    assert [lr_multiplier(s, "constant", 4, 0, 1.0) for s in range(6)] == pytest.approx([0.25, 0.5, 0.75, 1, 1, 1])
    with pytest.raises(ValueError, match="cosine, constant"):
        lr_multiplier(50, "linear", 10, 110, r)


def test_recipes_clipped_to_the_run():
    from unidex_policies.unidex_vla.config import UniDexVLAConfig

    paper = UniDexVLAConfig(preset="paper")
    assert (paper.warmup_steps, paper.decay_steps, paper.schedule) == (2000, 200_000, "cosine")
    warm, decay = resolve_steps(paper.warmup_steps, 300), resolve_steps(paper.decay_steps, 300)
    assert (warm, decay) == (300, 300)  # clipped to the 300-step run: the whole run warms up
    assert lr_multiplier(0, paper.schedule, warm, decay, paper.decay_lr_ratio) == pytest.approx(1 / 300)
    assert lr_multiplier(299, paper.schedule, warm, decay, paper.decay_lr_ratio) == pytest.approx(1.0)
    assert resolve_steps(0.05, 300) == 15
    assert resolve_steps(1.0, 300) == 300  # a float <= 1 is a fraction
    assert resolve_steps(1, 300) == 1  # an int is a step count
    assert resolve_steps(50, 300) == 50 and resolve_steps(0, 300) == 0
    tiny = UniDexVLAConfig(preset="tiny")  # the short recipe: 5 % warm-up, cosine over the whole run
    warm, decay = resolve_steps(tiny.warmup_steps, 300), resolve_steps(tiny.decay_steps, 300)
    assert (warm, decay) == (15, 300)
    assert lr_multiplier(299, tiny.schedule, warm, decay, tiny.decay_lr_ratio) == pytest.approx(
        tiny.decay_lr_ratio + (1 - tiny.decay_lr_ratio) * 0.5 * (1 + np.cos(np.pi * 284 / 285)))


@pytest.mark.lerobot
def test_lerobot_scheduler_matches_unidex_schedule(lerobot_cls):
    """``lerobot-train``'s scheduler of the recipe gives unidex train's learning rates."""
    from unidex_core.policy.lerobot import scheduler_preset
    from unidex_policies.unidex_vla.config import UniDexVLAConfig

    cfg = UniDexVLAConfig(preset="tiny")
    opt = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=1.0)
    sched = scheduler_preset(cfg).build(opt, 300)
    got = []
    for _ in range(300):
        got.append(sched.get_last_lr()[0])
        opt.step()
        sched.step()
    want = [lr_multiplier(s, "cosine", 15, 300, cfg.decay_lr_ratio) for s in range(300)]
    assert got == pytest.approx(want)


# === 7. list-policies ============================================================================================
def test_list_policies_json_and_parameter_counts(hands):
    from unidex_core.policy.train import make_normalizer
    from unidex_core.registry import get_registry

    res = subprocess.run([str(VENV_BIN / "unidex"), "list-policies", "--json"], capture_output=True, text=True,
                         timeout=120, cwd=REPO)
    assert res.returncode == 0, res.stderr
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    vla = rows["unidex-vla"]
    assert vla["lerobot_type"] == "unidex_vla"
    assert vla["action_space"] == "faas"
    assert set(vla["inputs"]) == {"pointcloud", "state", "language"}
    presets = {p["name"]: p for p in vla["presets"]}
    assert {"tiny", "small", "paper"} <= set(presets)
    assert presets["tiny"]["parameters"] < presets["small"]["parameters"] < presets["paper"]["parameters"]
    family = get_registry().policies.get("unidex-vla").load()
    norm = make_normalizer()
    for name in ("tiny", "small"):
        model = family.build(family.make_config(name), norm)
        assert sum(p.numel() for p in model.parameters()) == presets[name]["parameters"], name
        assert sum(b.numel() for b in model.buffers()) > 0  # the normaliser's buffers are not counted


def test_list_policies_does_not_import_torch():
    code = ("import sys, json, io, contextlib\n"
            "from unidex_core.cli import cli\n"
            "buf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf):\n"
            "    try:\n"
            "        cli(['list-policies', '--json'], standalone_mode=False)\n"
            "    except SystemExit as e:\n"
            "        assert not e.code, e.code\n"
            "names = [r['name'] for r in json.loads(buf.getvalue())]\n"
            "assert 'unidex-vla' in names, names\n"
            "assert 'torch' not in sys.modules, 'list-policies imported torch'\n"
            "print('ok')\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert res.returncode == 0 and res.stdout.strip().endswith("ok"), res.stdout + res.stderr
