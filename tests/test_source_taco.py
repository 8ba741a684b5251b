"""The TACO reader on a tiny fixture in the release layout (fake MANO model)."""

from __future__ import annotations

import pickle
import sys

import numpy as np
import pytest

from unidex_sources.taco.reader import taco_wrist_frame

pytest.importorskip("unidex_sources.taco", reason="the unidex-sources-taco plugin is not importable")

from source_support import fixture_frames, frames_by_seq, hand_matches  # noqa: E402
from unidex_core.sources import open_reader  # noqa: E402
from unidex_core.sources.mano import ENV_MANO_DIR, MANO_URL, ManoNotFoundError  # noqa: E402
from unidex_core.sources.mp4 import write_mp4_header  # noqa: E402
from unidex_sources.taco.reader import TacoReader, instruction, parse_triplet  # noqa: E402
from unidex_sources.taco.synthetic import FPS, SIZE, K, write_taco  # noqa: E402

TOL = 1e-5


@pytest.fixture
def fx(tmp_path):
    return write_taco(tmp_path / "taco")


def test_keypoints_come_back_in_unified_order_and_world_frame(fx):
    reader = TacoReader(mano_dir=fx.mano_dir)
    for sid, frames in fixture_frames(reader, fx, FPS, K, SIZE, camera_atol=1e-9).items():
        hand_dir = fx.folder(sid, "Hand_Poses")
        for f in frames:
            for side in ("left", "right"):
                exp = fx.keypoints[sid][side][f.index]
                hand = f.hands[side]
                if not hand_matches(hand, exp, TOL):
                    continue
                # the official UniDex TACO wrist convention, built from the keypoints (origin = MANO wrist)
                T_exp = taco_wrist_frame(exp)
                assert np.abs(hand.T_world_hand - T_exp).max() < TOL
                assert np.abs(hand.T_world_hand[:3, 3] - fx.T_world_hand[sid][side][f.index][:3, 3]).max() < TOL
        # centre joint 0: the wrist sits on hand_trans of the 1-based key f.index + 1
        data = pickle.loads((hand_dir / "right_hand.pkl").read_bytes())
        for f in frames:
            trans = np.asarray(data[f"{f.index + 1:05d}"]["hand_trans"], dtype=np.float64)
            assert np.abs(f.hands["right"].keypoints[0] - trans).max() < TOL
    dust = frames_by_seq(reader, fx.root)["Hand_Poses/(dust, roller, pan)/20230927_032"]
    assert [f.hands["left"].valid for f in dust] == [True, False, True]  # key "00002" absent


def test_images_depth_language_and_fps(fx):
    reader = TacoReader(mano_dir=fx.mano_dir)
    clips = list(reader.clips(fx.root))
    assert [c.language for c in clips] == ["dust the pan with the roller", "stir the bowl with the spoon"]
    assert all((c.start, c.end, c.clip_id) == (0, 3, "000") for c in clips)
    for sid, frames in frames_by_seq(reader, fx.root).items():
        for f in frames:
            assert f.rgb().shape == (SIZE[1], SIZE[0], 3)
            np.testing.assert_allclose(f.depth(), fx.depth_m[sid][f.index], atol=1e-6)  # 0.25 mm units
            assert f.mask is None and set(f.modalities) == {"rgb", "depth", "hands"}
    assert parse_triplet("(stir, spoon, bowl)") == ("stir", "spoon", "bowl")
    assert parse_triplet("stir spoon bowl") is None
    assert instruction("(cut, knife, apple)") == "cut the apple with the knife"


def test_fps_and_native_size_come_from_the_video(fx):
    sid = sorted(fx.sequences)[1]
    write_mp4_header(fx.folder(sid, "Egocentric_RGB_Videos") / "color.mp4", 3, 25.0, (SIZE[0] * 2, SIZE[1] * 2))
    reader = TacoReader(mano_dir=fx.mano_dir)
    seq = {s.id: s for s in reader.sequences(fx.root)}[sid]
    assert seq.fps == pytest.approx(25.0)
    f = next(next(iter(reader.clips(seq))).frames())
    # intrinsics are for the 32x24 video; the decoded frames are 16x12
    np.testing.assert_allclose(f.K, [[6.5, 0, 3.5], [0, 6.75, 2.5], [0, 0, 1]])


def test_numpy_pickles_work_and_torch_pickles_need_torch(fx, monkeypatch):
    if not fx.torch_tensors:
        pytest.skip("torch is not installed: the fixture wrote numpy pickles only")
    torch_sid, numpy_sid = sorted(fx.sequences)[1], sorted(fx.sequences)[0]
    monkeypatch.setitem(sys.modules, "torch", None)
    reader = TacoReader(mano_dir=fx.mano_dir)
    probs = reader.problems(fx.root)
    assert {p.sequence for p in probs} == {torch_sid}
    assert all("torch" in p.message and "install" in p.message for p in probs)
    frames = frames_by_seq(reader, fx.root)
    assert not any(f.hands[s].valid for f in frames[torch_sid] for s in ("left", "right"))
    assert all(f.hands["right"].valid for f in frames[numpy_sid])


def test_lost_rgb_frame_drops_the_images_and_keeps_the_hands(fx):
    sid = sorted(fx.sequences)[0]
    (fx.folder(sid, "Egocentric_RGB_Videos") / "colorframes" / "00002.jpg").unlink()
    reader = TacoReader(mano_dir=fx.mano_dir)
    probs = reader.problems(fx.root)
    assert [(p.sequence, p.severity) for p in probs] == [(sid, "error")]
    assert "2 frames" in probs[0].message and "3 extrinsics" in probs[0].message
    frames = frames_by_seq(reader, fx.root)[sid]
    assert len(frames) == 3 and all(f.rgb is None for f in frames)
    assert all(f.hands["right"].valid for f in frames)


def test_missing_depth_frame_is_reported(fx):
    sid = sorted(fx.sequences)[1]
    (fx.folder(sid, "Egocentric_Depth_Videos") / "depthframes" / "00001.png").unlink()
    reader = TacoReader(mano_dir=fx.mano_dir)
    probs = reader.problems(fx.root)
    assert len(probs) == 1 and probs[0].sequence == sid and "depthframes" in probs[0].message
    frames = frames_by_seq(reader, fx.root)[sid]
    assert all(f.depth is None for f in frames) and all(f.rgb is not None for f in frames)


def test_truncated_pose_file_and_wrong_units(fx):
    from unidex_core.sources.images import write_png

    a, b = sorted(fx.sequences)
    pkl = fx.folder(a, "Hand_Poses") / "right_hand.pkl"
    pkl.write_bytes(pkl.read_bytes()[:40])
    d = pickle.loads((fx.folder(b, "Hand_Poses") / "left_hand.pkl").read_bytes())
    d["00001"]["hand_trans"] = d["00001"]["hand_trans"] * 1000  # millimetres
    with open(fx.folder(b, "Hand_Poses") / "left_hand.pkl", "wb") as f:
        pickle.dump(d, f)
    eight_bit = np.ones((SIZE[1], SIZE[0]), np.uint8)
    write_png(fx.folder(b, "Egocentric_Depth_Videos") / "depthframes" / "00000.png", eight_bit)
    reader = TacoReader(mano_dir=fx.mano_dir)
    msgs = {p.sequence: [] for p in reader.problems(fx.root)}
    for p in reader.problems(fx.root):
        assert p.severity == "error"
        msgs[p.sequence].append(p.message)
    assert any("right_hand.pkl" in m and "truncated or corrupt" in m for m in msgs[a])
    assert any("wrong unit" in m and "00001" in m for m in msgs[b])
    assert any("16-bit" in m and "0.25 mm" in m for m in msgs[b])
    frames = frames_by_seq(reader, fx.root)
    assert not any(f.hands["right"].valid for f in frames[a])
    assert [f.hands["left"].valid for f in frames[a]] == [True, False, True]  # untouched (key 00002 is absent)
    assert [f.hands["left"].valid for f in frames[b]] == [False, True, True]


def test_broken_extrinsics_and_empty_folder(fx, tmp_path):
    a, b = sorted(fx.sequences)
    ext = fx.folder(a, "Egocentric_Camera_Parameters") / "egocentric_frame_extrinsic.npy"
    E = np.load(ext)
    E[:, :3, 3] *= 1000.0  # millimetres
    np.save(ext, E)
    reader = TacoReader(mano_dir=fx.mano_dir)
    seqs = reader.sequences(fx.root)  # listing does not crash
    assert len(seqs) == 2 and {s.id: s.num_frames for s in seqs}[a] is None
    probs = reader.problems(fx.root)
    assert [(p.sequence, p.severity) for p in probs] == [(a, "error")] and "wrong unit" in probs[0].message
    (tmp_path / "empty").mkdir()
    assert reader.sequences(tmp_path / "empty") == []
    assert "no taco sequence" in reader.problems(tmp_path / "empty")[0].message
    assert not reader.can_read(tmp_path / "empty") and reader.can_read(fx.root)


def test_without_mano_it_says_where_to_get_it(monkeypatch):
    monkeypatch.delenv(ENV_MANO_DIR, raising=False)
    with pytest.raises(ManoNotFoundError) as err:
        TacoReader()
    assert MANO_URL in str(err.value) and ENV_MANO_DIR in str(err.value)


def test_plugin_registers_and_detects(fx, unidex_registry):
    import unidex_sources.taco as plugin

    reg = unidex_registry(plugin)
    assert reg.sources.get("taco").reader == "unidex_sources.taco.reader:TacoReader"
    assert reg.detect_source(fx.root) == "taco" and reg.detect_source(fx.mano_dir) is None
    assert len(open_reader("taco", mano_dir=str(fx.mano_dir)).sequences(fx.root)) == 2


def test_a_missing_left_model_is_a_problem_not_a_crash(fx, tmp_path):
    import shutil

    only_right = tmp_path / "mano_right_only"
    only_right.mkdir()
    shutil.copy(fx.mano_dir / "MANO_RIGHT.pkl", only_right)
    reader = TacoReader(mano_dir=only_right)
    probs = reader.problems(fx.root)
    assert len(probs) == 2 and all("left hand needs MANO" in p.message and "MANO_LEFT.pkl" in p.message for p in probs)
