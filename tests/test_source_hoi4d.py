"""The HOI4D reader on a tiny fixture in the release layout (fake MANO model)."""

from __future__ import annotations

import pickle
import shutil

import numpy as np
import pytest

pytest.importorskip("unidex_sources.hoi4d", reason="the unidex-sources-hoi4d plugin is not importable")

from source_support import fixture_frames, frames_by_seq, hand_matches  # noqa: E402
from unidex_core.errors import InputError  # noqa: E402
from unidex_core.sources import open_reader  # noqa: E402
from unidex_core.sources.mano import ENV_MANO_DIR, MANO_URL, ManoNotFoundError  # noqa: E402
from unidex_sources.hoi4d.reader import Hoi4dReader  # noqa: E402
from unidex_sources.hoi4d.synthetic import SIZE, K, write_hoi4d  # noqa: E402

TOL = 1e-5


@pytest.fixture
def fx(tmp_path):
    return write_hoi4d(tmp_path / "hoi4d")


def test_keypoints_come_back_in_unified_order_and_world_frame(fx):
    got = fixture_frames(Hoi4dReader(mano_dir=fx.mano_dir), fx, 15.0, K, SIZE, camera_atol=1e-12)
    for sid, frames in got.items():
        for f in frames:
            for side in ("left", "right"):
                hand = f.hands[side]
                if not hand_matches(hand, fx.keypoints[sid][side][f.index], TOL):
                    continue
                assert np.abs(hand.T_world_hand - fx.T_world_hand[sid][side][f.index]).max() < TOL
                # the wrist pose sits on the wrist keypoint
                assert np.abs(hand.T_world_hand[:3, 3] - hand.keypoints[0]).max() < TOL
    # the fixture's left hand lacks 1.pickle in the first sequence only
    first = got[sorted(fx.sequences)[0]]
    assert [f.hands["left"].valid for f in first] == [True, False, True]


def test_images_depth_and_masks(fx):
    reader = Hoi4dReader(mano_dir=fx.mano_dir)
    got = frames_by_seq(reader, fx.root)
    for sid, frames in got.items():
        for f in frames:
            assert f.rgb().shape == (SIZE[1], SIZE[0], 3) and f.rgb().dtype == np.uint8
            d = f.depth()
            assert d.dtype == np.float32 and d.shape == (SIZE[1], SIZE[0])
            np.testing.assert_allclose(d, fx.depth_m[sid][f.index], atol=1e-6)  # millimetres -> metres
            assert d[0, 0] == 0.0
            m = f.mask()
            assert m.dtype == bool and m[3, 4] and not m[7, 10]  # right hand yes, object no
            # the left-hand colour (label 6) is a hand only for category C8
            assert m[10, 2] == ("/C8/" in sid)
            assert set(f.modalities) == {"rgb", "depth", "mask", "hands"}


def test_language_clips_and_events(fx):
    reader = Hoi4dReader(mano_dir=fx.mano_dir)
    clips = list(reader.clips(fx.root))
    assert [c.language for c in clips] == ["fill the mug with water from a kettle",
                                           "pour the water from the bucket into another bucket"]
    assert all((c.start, c.end, c.fps) == (0, 3, pytest.approx(15.0)) for c in clips)
    ev = list(Hoi4dReader(mano_dir=fx.mano_dir, clips="events").clips(fx.root))
    assert [(c.language, c.start, c.end) for c in ev[:2]] == [("grasp the mug", 0, 1), ("pickup the mug", 1, 3)]
    assert [f.index for f in ev[1].frames()] == [1, 2]
    with pytest.raises(InputError, match="valid: task, events"):
        Hoi4dReader(mano_dir=fx.mano_dir, clips="bogus")
    with pytest.raises(InputError, match="valid options: mano_dir, clips"):
        Hoi4dReader(mano_dir=fx.mano_dir, depth_scale=2)


def test_release_folder_as_input_finds_sibling_hand_poses(fx):
    reader = Hoi4dReader(mano_dir=fx.mano_dir)
    root = fx.root / "HOI4D_release"
    seqs = reader.sequences(root)
    assert [s.id for s in seqs] == [k.removeprefix("HOI4D_release/") for k in sorted(fx.sequences)]
    clip = next(iter(reader.clips(seqs[0])))
    f = next(iter(clip.frames()))
    exp = fx.keypoints[sorted(fx.sequences)[0]]["right"][0]
    assert np.abs(f.hands["right"].keypoints - exp).max() < TOL
    # a fresh reader (another process) rebuilds the sequence from its metadata
    again = Hoi4dReader(mano_dir=fx.mano_dir)
    assert len(list(next(iter(again.clips(seqs[0]))).frames())) == 3


def test_without_mano_it_says_where_to_get_it(fx, monkeypatch):
    monkeypatch.delenv(ENV_MANO_DIR, raising=False)
    with pytest.raises(ManoNotFoundError) as err:
        Hoi4dReader()
    assert MANO_URL in str(err.value) and "--mano-dir" in str(err.value)
    monkeypatch.setenv(ENV_MANO_DIR, str(fx.mano_dir))
    assert len(Hoi4dReader().sequences(fx.root)) == 2


def _problems(reader, root):
    return {(p.sequence, p.severity): p.message for p in reader.problems(root)}


def test_missing_depth_frame_is_reported_and_frames_still_load(fx):
    sid = sorted(fx.sequences)[0]
    (fx.sequences[sid] / "align_depth" / "00001.png").unlink()
    reader = Hoi4dReader(mano_dir=fx.mano_dir)
    probs = reader.problems(fx.root)
    assert [(p.sequence, p.severity) for p in probs] == [(sid, "error")]
    assert "00001.png" in probs[0].message and "depth" in probs[0].message
    frames = frames_by_seq(reader, fx.root)[sid]
    assert frames[1].depth is None and frames[0].depth() is not None
    assert frames[1].hands["right"].valid


def test_truncated_and_corrupt_pose_files(fx):
    sid, other = sorted(fx.sequences)
    hdir = fx.hand_files[sid]["right"]
    raw = (hdir / "2.pickle").read_bytes()
    (hdir / "2.pickle").write_bytes(raw[: len(raw) // 2])  # truncated
    (hdir / "0.pickle").write_bytes(pickle.dumps({"poseCoeff": np.zeros(40), "beta": np.zeros(10),
                                                  "trans": np.zeros(3)}))  # wrong length
    reader = Hoi4dReader(mano_dir=fx.mano_dir)
    probs = [p for p in reader.problems(fx.root)]
    msgs = " | ".join(p.message for p in probs)
    assert {p.sequence for p in probs} == {sid} and all(p.severity == "error" for p in probs)
    assert "2.pickle" in msgs and "truncated or corrupt" in msgs and "poseCoeff" in msgs and "expected 48" in msgs
    frames = frames_by_seq(reader, fx.root)
    assert [f.hands["right"].valid for f in frames[sid]] == [False, True, False]
    assert all(f.hands["right"].valid for f in frames[other])


def test_wrong_units_are_reported(fx):
    from unidex_core.sources.images import write_png

    sid, other = sorted(fx.sequences)
    write_png(fx.sequences[sid] / "align_depth" / "00000.png", np.full((SIZE[1], SIZE[0]), 200, np.uint8))
    hdir = fx.hand_files[other]["left"]
    d = pickle.loads((hdir / "1.pickle").read_bytes())
    d["trans"] = d["trans"] * 1000.0  # millimetres instead of metres
    (hdir / "1.pickle").write_bytes(pickle.dumps(d))
    probs = _problems(Hoi4dReader(mano_dir=fx.mano_dir), fx.root)
    assert "16-bit" in probs[(sid, "error")] and "millimetres" in probs[(sid, "error")]
    assert "wrong unit" in probs[(other, "error")] and "1.pickle" in probs[(other, "error")]


def test_empty_and_missing_folders(tmp_path, fx):
    reader = Hoi4dReader(mano_dir=fx.mano_dir)
    (tmp_path / "empty").mkdir()
    assert reader.sequences(tmp_path / "empty") == []
    probs = reader.problems(tmp_path / "empty")
    assert len(probs) == 1 and probs[0].sequence is None and "no hoi4d sequence" in probs[0].message
    assert "does not exist" in reader.problems(tmp_path / "nope")[0].message
    assert not reader.can_read(tmp_path / "empty") and reader.can_read(fx.root)
    # a sequence folder emptied of everything but its hand poses is listed with problems, not a crash
    sid = sorted(fx.sequences)[0]
    for sub in ("align_rgb", "align_depth"):
        shutil.rmtree(fx.sequences[sid] / sub)
    probs = reader.problems(fx.root)
    assert any(p.sequence == sid and "colour" in p.message for p in probs)
    assert len(reader.sequences(fx.root)) == 2


def test_plugin_registers_and_detects(fx, unidex_registry):
    import unidex_sources.hoi4d as plugin

    reg = unidex_registry(plugin)
    assert reg.sources.get("hoi4d").reader == "unidex_sources.hoi4d.reader:Hoi4dReader"
    assert reg.detect_source(fx.root) == "hoi4d"
    assert reg.detect_source(fx.mano_dir) is None
    reader = open_reader("hoi4d", mano_dir=str(fx.mano_dir), clips=None)
    assert len(reader.sequences(fx.root)) == 2
