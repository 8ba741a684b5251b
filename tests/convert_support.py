"""Helpers of the conversion tests (tests/test_convert*.py): installed plugins, small inputs, expectations."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from unidex_core.registry import Registry

REPO = Path(__file__).resolve().parents[1]
HOT3D_SAMPLE = REPO.parent / "shared" / "reference" / "hot3d-sample"

_REGISTRY: dict[str, Registry] = {}


def installed_registry():
    """The registry of the installed plugins (discovery is blocked in the suite; built once)."""
    from unidex_core.registry import build_registry

    if "reg" not in _REGISTRY:
        _REGISTRY["reg"] = build_registry(discover=True)
    return _REGISTRY["reg"]


def write_synthetic_h2o(root: Path, sequences: int = 1, frames: int = 12, size=(96, 72), two_hands: bool = False,
                        no_hand: tuple[int, ...] = (), hide: dict[int, slice] | None = None,
                        with_mask: bool = True) -> Path:
    """``sequences`` synthetic recordings (seeds 0..) as H2O sequences ``subject1/h1/<i>`` (one clip each).

    ``no_hand``: sequences whose hands are never annotated; ``hide``: sequence -> frames with no hand;
    ``with_mask``: store the human-hand masks (``mask/``), else the converter falls back to the geometric mask.
    """
    from unidex_core.synthetic import make_recording
    from unidex_sources.h2o.synthetic import write_h2o_recording

    for i in range(sequences):
        rec = make_recording(frames=frames, size=size, two_hands=two_hands, seed=i)
        kps = {s: v.copy() for s, v in rec.keypoints.items()}
        if i in no_hand:
            kps = {s: np.full_like(v, np.nan) for s, v in kps.items()}
        if hide and i in hide:
            for v in kps.values():
                v[hide[i]] = np.nan
        write_h2o_recording(root, rec.rgb, rec.depth, rec.K, rec.T_world_camera, kps,
                            labels=np.ones(frames, int), mask=rec.hand_mask if with_mask else None,
                            sequence=f"subject1/h1/{i}")
    return root


def side_valid(frames, side: str) -> np.ndarray:
    """``(T,)`` whether the source annotated ``side`` (finite keypoints and pose) in each frame."""
    return np.array([f.hand(side).valid and np.isfinite(f.hand(side).keypoints).all()
                     and np.isfinite(f.hand(side).T_world_hand).all() for f in frames])


def check_episodes(out: Path, reader, root, hands, points: int | None, reg) -> dict:
    """Assert the dataset at ``out`` holds one episode per (clip, hand) with the right shapes, masks, tasks.

    Returns ``{key: (clip, episode arrays)}``.
    """
    import json

    from unidex_core import faas
    from unidex_core.exchange import load_dataset
    from unidex_core.pipeline.episode import episode_task

    ds = load_dataset(out)
    assert ds.validate() == []
    assert ds.complete
    info = json.loads((out / "meta" / "info.json").read_text())
    feats = info["features"]
    assert feats["observation.state"]["shape"] == [82] and feats["observation.state"]["dtype"] == "float32"
    assert feats["action"]["shape"] == [82]
    assert feats["observation.faas_mask"] == {"dtype": "bool", "shape": [82], "names": faas.dim_names()}
    assert feats["retarget.residual_mm"]["shape"] == [10] and feats["retarget.converged"]["shape"] == [2]
    if points:
        assert feats["observation.pointcloud"]["shape"] == [points, 6]
        assert feats["observation.pointcloud"]["dtype"] == "float32"
    else:
        assert "observation.pointcloud" not in feats
    clips = list(reader.clips(root))
    assert ds.num_episodes == len(clips) * len(hands)
    meta = json.loads((out / "meta" / "unidex.json").read_text())
    assert meta["hands"] == list(hands) and meta["source"] == reader.name
    got = {}
    for clip in clips:
        frames = list(clip.frames())
        for hand in hands:
            spec = reg.hands.get(hand)
            key = f"{clip.sequence.id}/{clip.clip_id}/{hand}"
            ep = ds.episode_by_key(key)
            idx = ds.keys[key]
            assert ds.episode_task(idx) == episode_task(clip, spec)
            if clip.language:
                assert clip.language in ds.episode_task(idx)
            valid = {s: side_valid(frames, s) & (s in spec.sides) for s in faas.SIDE_ORDER}
            anyv = np.flatnonzero(valid["right"] | valid["left"])
            kept = slice(anyv[0], anyv[-1] + 1)
            n = anyv[-1] + 1 - anyv[0]
            assert len(ep["observation.state"]) == n, key
            for k in ("observation.state", "action"):
                assert ep[k].shape == (n, 82) and ep[k].dtype == np.float32
            if points:
                pc = ep["observation.pointcloud"]
                assert pc.shape == (n, points, 6) and np.isfinite(pc).all()
                assert ((pc[..., 3:] >= 0) & (pc[..., 3:] <= 1)).all()
            m = ep["observation.faas_mask"]
            for side in faas.SIDE_ORDER:
                v = valid[side][kept]
                driven = faas.slot_mask(spec, [side])
                # driven slots True where the side is present, everything of an absent side False
                np.testing.assert_array_equal(m[:, faas.WRIST[side]], np.repeat(v[:, None], 9, 1), err_msg=key)
                np.testing.assert_array_equal(m[:, faas.JOINTS[side]],
                                              v[:, None] & driven[faas.JOINTS[side]][None], err_msg=key)
                absent = ~v
                np.testing.assert_allclose(ep["observation.state"][absent][:, faas.WRIST[side]],
                                           np.tile(faas.UNSEEN_POSE9, (absent.sum(), 1)), err_msg=key)
                assert (ep["observation.state"][absent][:, faas.JOINTS[side]] == 0).all()
                r = ep["retarget.residual_mm"].reshape(n, 2, 5)[:, faas.SIDE_ORDER.index(side)]
                assert np.isnan(r[absent]).all()
                assert np.isfinite(r[v][:, [faas.FINGERS.index(f) for f in spec.fingers]]).all()
            # action = the next frame's state where the side is present there, its wrist in the world frame
            # (the camera pose from the reader, not from the dataset)
            st, act = ep["observation.state"], ep["action"]
            T_world_camera = np.stack([f.T_world_camera for f in frames])[kept]
            np.testing.assert_allclose(ep["observation.T_world_camera"], faas.pose9d_from_matrix(T_world_camera),
                                       atol=1e-6)
            for side in faas.SIDE_ORDER:
                v = valid[side][kept]
                for t in range(n):
                    nxt = min(t + 1, n - 1)
                    if v[nxt]:
                        np.testing.assert_array_equal(act[t, faas.JOINTS[side]], st[nxt, faas.JOINTS[side]])
                        world = T_world_camera[nxt] @ faas.matrix_from_pose9d(st[nxt, faas.WRIST[side]])
                        np.testing.assert_allclose(act[t, faas.WRIST[side]], faas.pose9d_from_matrix(world),
                                                   atol=1e-5, err_msg=key)
            got[key] = (clip, ep)
    return got


def run_cli(*args, env=None, timeout=300, **kw) -> subprocess.CompletedProcess:
    """``python -m unidex_core.cli ARGS`` in a subprocess (real plugin discovery, no test registry)."""
    e = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-c", "from unidex_core.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=e, **kw)


def assert_same_datasets(a: Path, b: Path) -> None:
    """The same episodes (keys, order, tasks) with identical arrays, and byte-identical videos."""
    from unidex_core.exchange import load_dataset

    da, db = load_dataset(a), load_dataset(b)
    assert da.keys == db.keys
    assert da.tasks == db.tasks
    assert da.video_keys == db.video_keys
    for i in range(da.num_episodes):
        ea, eb = da.episode(i), db.episode(i)
        assert ea.keys() == eb.keys()
        for k in ea:
            np.testing.assert_array_equal(ea[k], eb[k], err_msg=f"episode {i} {k}")
        for k in da.video_keys:
            assert da.video_file(i, k).read_bytes() == db.video_file(i, k).read_bytes(), f"episode {i} {k}"
