"""The HOT3D reader: a synthetic fixture in the release layout and the real Aria sample (P0003)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

pytest.importorskip("unidex_sources.hot3d", reason="the unidex-sources-hot3d plugin is not importable")

from source_support import hand_matches  # noqa: E402
from unidex_core.sources import FINGERTIPS, SourceReader, bone_lengths  # noqa: E402
from unidex_core.sources.inspect import sequence_frames  # noqa: E402
from unidex_sources.hot3d.reader import Hot3DReader, rotation_from_quat_wxyz  # noqa: E402
from unidex_sources.hot3d.synthetic import SEQUENCE, TIMESTAMPS_NS, write_hot3d  # noqa: E402

TOL = 1e-5


@pytest.fixture
def fx(tmp_path):
    return write_hot3d(tmp_path / "hot3d")


def frames(reader, root):
    (seq,) = reader.sequences(root)
    return seq, sequence_frames(reader, seq)


def test_fixture_keypoints_in_unified_order_and_world_frame(fx):
    reader = Hot3DReader()
    assert isinstance(reader, SourceReader) and reader.can_read(fx.root)
    seq, fr = frames(reader, fx.root)
    assert seq.id == SEQUENCE and seq.meta["headset"] == "Aria"
    assert reader.problems(fx.root)[0].message.startswith("no pre-extracted RGB/")  # the only remark
    assert len(reader.problems(fx.root)) == 1
    assert [f.key for f in fr] == [str(t) for t in TIMESTAMPS_NS]
    for f in fr:
        assert f.timestamp_s == pytest.approx(TIMESTAMPS_NS[f.index] * 1e-9)
        np.testing.assert_allclose(f.T_world_camera, fx.T_world_device[f.index], atol=1e-12)
        assert f.rgb is None and f.depth is None and np.isnan(f.K).all()
        for side in ("left", "right"):
            h = f.hands[side]
            if not hand_matches(h, fx.keypoints[side][f.index], TOL):
                continue
            assert h.confidence == 1.0
            assert np.abs(h.T_world_hand - fx.T_world_hand[side][f.index]).max() < TOL
    assert [f.hands["right"].valid for f in fr] == [True, False, True]


def test_fixture_images_intrinsics_and_prompt_clips(tmp_path):
    fx = write_hot3d(tmp_path / "h", with_images=True, with_prompt=True)
    reader = Hot3DReader()
    assert reader.problems(fx.root) == []
    (clip,) = list(reader.clips(fx.root))
    assert (clip.start, clip.end, clip.language) == (1, 3, "pick up the mug")
    assert clip.fps == pytest.approx(1e9 / (TIMESTAMPS_NS[1] - TIMESTAMPS_NS[0]), rel=1e-3)
    f = next(clip.frames())
    assert f.index == 1 and f.modalities == ("rgb", "hands")
    assert f.rgb().shape == (16, 16, 3) and f.image_size == (16, 16)
    np.testing.assert_allclose(f.K, fx.K)


def test_stream_option_keeps_one_camera_stream(fx):
    (clip,) = Hot3DReader(stream="214-1").clips(fx.root)
    assert clip.num_frames == 3
    (p,) = Hot3DReader(stream="214-2").problems(fx.root)
    assert p.severity == "error" and "did you mean '214-1'" in p.message


def test_default_stream_is_rgb_and_other_streams_are_options(fx):
    ts = TIMESTAMPS_NS
    # a SLAM stream 0.09 ms after each RGB timestamp, with hand poses at both (as in the release)
    jl = fx.path / "umetrack_hand_pose_trajectory.jsonl"
    lines = [json.loads(x) for x in jl.read_text().splitlines()]
    jl.write_text("\n".join(json.dumps(r) for r in lines + [{**r, "timestamp_ns": r["timestamp_ns"] + 90_000}
                                                              for r in lines]) + "\n")
    mask = fx.path / "masks" / "mask_hand_pose_available.csv"
    mask.write_text(mask.read_text() + "".join(f"{t + 90_000},1201-1,True\n{t + 90_000},1201-2,True\n" for t in ts))
    (clip,) = Hot3DReader().clips(fx.root)
    assert [int(f.key) for f in clip.frames()] == list(ts) and clip.sequence.meta["stream"] == "214-1"
    (slam,) = Hot3DReader(stream="1201-2").clips(fx.root)
    assert [int(f.key) for f in slam.frames()] == [t + 90_000 for t in ts]
    (both,) = Hot3DReader(stream="all").clips(fx.root)
    assert both.num_frames == 6 and both.sequence.meta["stream"] == "all"
    # a sequence without the RGB stream (Quest 3) takes its first stream
    mask.write_text("timestamp[ns],stream_id,mask\n" + "".join(f"{t + 90_000},1201-2,True\n{t + 90_000},1201-1,True\n"
                                                                for t in ts))
    (quest,) = Hot3DReader().clips(fx.root)
    assert quest.sequence.meta["stream"] == "1201-1" and quest.num_frames == 3
    # without the mask file: every timestamp, and a warning that says why
    mask.unlink()
    (clip,) = Hot3DReader().clips(fx.root)
    assert clip.num_frames == 6
    assert any("every hand-pose timestamp is kept" in p.message for p in Hot3DReader().problems(fx.root))


def test_bad_input_is_reported_per_sequence(fx, tmp_path):
    # a second, broken copy next to the good one
    bad = fx.root / "Aria" / "P0004_broken"
    shutil.copytree(fx.path, bad)
    jl = bad / "umetrack_hand_pose_trajectory.jsonl"
    text = jl.read_text()
    jl.write_text(text[: len(text) - 40])  # truncated last line
    reader = Hot3DReader()
    probs = [p for p in reader.problems(fx.root) if "RGB/" not in p.message]
    assert [p.sequence for p in probs] == ["Aria/P0004_broken"]
    assert "line 3: truncated or not valid JSON" in probs[0].message
    got = {c.sequence.id: c.num_frames for c in reader.clips(fx.root)}
    assert got == {SEQUENCE: 3, "Aria/P0004_broken": 2}

    # a profile in metres: a clear unit error for that sequence, the other one still reads
    prof = json.loads((bad / "umetrack_hand_user_profile.json").read_text())
    for k in ("joint_rest_positions", "landmark_rest_positions"):
        prof["hand_model"][k] = (np.asarray(prof["hand_model"][k]) / 1000).tolist()
    (bad / "umetrack_hand_user_profile.json").write_text(json.dumps(prof))
    probs = Hot3DReader().problems(fx.root)
    assert any(p.sequence == "Aria/P0004_broken" and "looks like metres" in p.message for p in probs)

    # wrist translations in millimetres
    lines = [json.loads(x) for x in (fx.path / "umetrack_hand_pose_trajectory.jsonl").read_text().splitlines()]
    for rec in lines:
        for h in rec["hand_poses"].values():
            h["wrist_xform"]["t_xyz"] = [1000 * v for v in h["wrist_xform"]["t_xyz"]]
    jl.write_text("\n".join(json.dumps(r) for r in lines))
    (bad / "umetrack_hand_user_profile.json").write_text((fx.path / "umetrack_hand_user_profile.json").read_text())
    probs = Hot3DReader().problems(fx.root)
    assert any(p.sequence == "Aria/P0004_broken" and "looks like millimetres" in p.message for p in probs)

    # a missing profile
    (bad / "umetrack_hand_user_profile.json").unlink()
    probs = Hot3DReader().problems(fx.root)
    assert any(p.sequence == "Aria/P0004_broken" and "is missing (the hand profile" in p.message for p in probs)

    # an empty folder and a missing one
    (tmp_path / "empty").mkdir()
    (p,) = Hot3DReader().problems(tmp_path / "empty")
    assert p.sequence is None and "no hot3d sequence" in p.message
    assert not Hot3DReader().can_read(tmp_path / "empty")
    (p,) = Hot3DReader().problems(tmp_path / "absent")
    assert "does not exist" in p.message


def test_mano_only_sequence_says_what_is_missing(fx):
    (fx.path / "umetrack_hand_pose_trajectory.jsonl").rename(fx.path / "mano_hand_pose_trajectory.jsonl")
    (p,) = [p for p in Hot3DReader().problems(fx.root) if p.severity == "error"]
    assert "mano_hand_pose_trajectory.jsonl but no umetrack_hand_pose_trajectory.jsonl" in p.message


def test_plugin_registers_and_detects(fx, unidex_registry, tmp_path):
    import unidex_sources.hot3d as plugin

    reg = unidex_registry(plugin)
    assert reg.sources.names() == ["hot3d"]
    from unidex_core.testing import check_source

    report = check_source(reg.sources.get("hot3d"))
    assert report["round_trip"] is None and "no synthetic writer" in report["skipped"]
    assert reg.detect_source(fx.root) == "hot3d"
    (tmp_path / "other").mkdir()
    assert reg.detect_source(tmp_path / "other") is None


# --- the real sample --------------------------------------------------------------------------
def _real_root():
    from conftest import SHARED

    root = SHARED / "reference" / "hot3d-sample"
    if not root.is_dir():
        pytest.skip(f"the real HOT3D sample is not at {root} (shared/reference is absent on this machine)")
    return root


@pytest.fixture(scope="module")
def real(request):
    root = _real_root()
    reader = Hot3DReader(stream="all")
    (seq,) = reader.sequences(root)
    return root, seq, sequence_frames(reader, seq)


def _mask_timestamps(seq, stream):
    import csv

    with open(seq.path / "masks" / "mask_hand_pose_available.csv", newline="") as f:
        return sorted(int(r["timestamp[ns]"]) for r in csv.DictReader(f) if r["stream_id"] == stream)


@pytest.mark.reference
def test_real_sample_default_is_the_rgb_stream_at_30_fps():
    root = _real_root()
    reader = Hot3DReader()
    (seq,) = reader.sequences(root)
    (clip,) = reader.clips(seq)
    fr = list(clip.frames())
    # one stream: exactly the RGB stream's timestamps (34 of the 68 hand-pose lines)
    assert clip.sequence.meta["stream"] == "214-1"
    assert [int(f.key) for f in fr] == _mask_timestamps(seq, "214-1") and len(fr) == 34
    assert clip.fps == pytest.approx(30.0, abs=0.1)
    dt = np.diff([f.timestamp_s for f in fr])
    assert (dt > 0).all()  # monotonically increasing
    assert dt.min() > 0.03 and dt.max() < 0.037  # no near-duplicate pair (interleaved streams are 0.07-0.1 ms apart)
    assert not [p for p in reader.problems(root) if "stream" in p.message]

    # the other stream is an option, and 'all' the old interleaving
    (slam,) = Hot3DReader(stream="1201-1").clips(seq)
    keys = [int(f.key) for f in slam.frames()]
    assert keys == _mask_timestamps(seq, "1201-1") and not set(keys) & set(_mask_timestamps(seq, "214-1"))
    assert slam.sequence.meta["stream"] == "1201-1" and slam.fps == pytest.approx(30.0, abs=0.1)
    (both,) = Hot3DReader(stream="all").clips(seq)
    assert both.num_frames == 68 and both.fps == pytest.approx(60.9, abs=0.1)
    assert np.diff([f.timestamp_s for f in both.frames()]).min() < 1e-3  # the pairs the default avoids


@pytest.mark.reference
def test_real_sample_all_68_timestamps_both_hands(real):
    root, seq, fr = real
    assert seq.id == "Aria/P0003_c701bd11"
    lines = [json.loads(x) for x in (seq.path / "umetrack_hand_pose_trajectory.jsonl").read_text().splitlines()]
    assert len(fr) == len(lines) == 68
    assert [int(f.key) for f in fr] == sorted(r["timestamp_ns"] for r in lines)
    assert all(f.hands["left"].valid and f.hands["right"].valid for f in fr)
    assert all(np.isfinite(f.T_world_camera).all() for f in fr)


@pytest.mark.reference
def test_real_sample_bone_lengths_fingertips_and_wrist(real):
    root, seq, fr = real
    lines = {json.loads(x)["timestamp_ns"]: json.loads(x)
             for x in (seq.path / "umetrack_hand_pose_trajectory.jsonl").read_text().splitlines()}
    for side, key in (("left", "0"), ("right", "1")):
        kp = np.stack([f.hands[side].keypoints for f in fr])
        bl = bone_lengths(kp)
        assert bl.std(axis=0).max() < 0.5e-3, side
        assert (bl.mean(axis=0) > 0.01).all()
        tips = np.linalg.norm(kp[:, list(FINGERTIPS)] - kp[:, :1], axis=-1)
        assert tips.min() > 0.06 and tips.max() < 0.25, (side, tips.min(), tips.max())
        for f in fr:
            wx = lines[int(f.key)]["hand_poses"][key]["wrist_xform"]
            T = f.hands[side].T_world_hand
            np.testing.assert_allclose(T[:3, 3], wx["t_xyz"], atol=1e-12)
            np.testing.assert_allclose(T[:3, :3], rotation_from_quat_wxyz(wx["q_wxyz"]), atol=1e-12)
            np.testing.assert_allclose(f.hands[side].keypoints[0], wx["t_xyz"], atol=1e-9)
        # handedness: a right hand's (index MCP - wrist) x (little MCP - wrist) points to the palm side,
        # where the fingers curl; a left hand's points the other way
        n = np.cross(kp[:, 5] - kp[:, 0], kp[:, 17] - kp[:, 0])
        curl = np.einsum("ni,ni->n", n, kp[:, 12] - kp[:, 9])
        assert (np.sign(curl) == (1 if side == "right" else -1)).all(), side
