"""The H2O reader on a tiny fixture in the release layout (cam4, 3 frames, 32x18 images)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("unidex_sources.h2o", reason="the unidex-sources-h2o plugin is not importable")

from source_support import hand_matches  # noqa: E402
from unidex_core.sources import SourceReader  # noqa: E402
from unidex_core.sources.images import write_png  # noqa: E402
from unidex_core.sources.inspect import sequence_frames  # noqa: E402
from unidex_sources.h2o.reader import ACTION_LABELS, H2OReader  # noqa: E402
from unidex_sources.h2o.synthetic import SIZE, write_h2o  # noqa: E402

TOL = 1e-5


@pytest.fixture
def fx(tmp_path):
    return write_h2o(tmp_path / "h2o")


def all_frames(reader, root, sid="subject1/h1/0"):
    seq = next(s for s in reader.sequences(root) if s.id == sid)
    return seq, sequence_frames(reader, seq)


def test_action_table():
    assert len(ACTION_LABELS) == 37
    assert (ACTION_LABELS[1], ACTION_LABELS[23], ACTION_LABELS[36]) == ("grab book", "pour milk", "squeeze lotion")


def test_keypoints_come_back_in_unified_order_and_world_frame(fx):
    reader = H2OReader()
    assert isinstance(reader, SourceReader) and reader.can_read(fx.root)
    (seq,) = reader.sequences(fx.root)
    assert seq.id == "subject1/h1/0" and seq.fps == 30.0
    assert seq.meta == {"camera": "cam4", "subject": "subject1", "environment": "h1", "take": 0}
    assert reader.problems(fx.root) == []
    # no clip covers background frame 0, so read the frames of a label-free copy too
    for labelled in (True, False):
        if not labelled:
            for p in (fx.cam4 / "action_label").iterdir():
                p.unlink()
            (fx.cam4 / "action_label").rmdir()
            reader = H2OReader()
        _, fr = all_frames(reader, fx.root)
        assert [f.index for f in fr] == ([1, 2] if labelled else [0, 1, 2])
        for f in fr:
            assert f.key == f"{f.index:06d}" and f.timestamp_s == pytest.approx(f.index / 30)
            np.testing.assert_allclose(f.T_world_camera, fx.T_world_camera[f.index], atol=1e-12)
            for side in ("left", "right"):
                exp = fx.keypoints[side][f.index]
                h = f.hands[side]
                if not hand_matches(h, exp, TOL):
                    continue
                # no stored rotation: the palm frame from the keypoints, on the wrist
                np.testing.assert_allclose(h.T_world_hand[:3, 3], exp[0], atol=TOL)
                R = h.T_world_hand[:3, :3]
                np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert [f.hands["left"].valid for f in fr] == [True, False, True]


def test_images_depth_and_intrinsics(fx):
    _, fr = all_frames(H2OReader(), fx.root)
    for f in fr:
        assert f.image_size == SIZE and f.modalities == ("rgb", "depth", "hands")
        np.testing.assert_allclose(f.K, fx.K, atol=1e-9)
        np.testing.assert_array_equal(f.rgb(), fx.rgb[f.index])
        d = f.depth()
        assert d.dtype == np.float32 and d.shape == (SIZE[1], SIZE[0])
        np.testing.assert_allclose(d, fx.depth_m[f.index], atol=1e-6)  # millimetres -> metres
        assert 0.79 < d.min() and d.max() < 1.4


def test_full_resolution_intrinsics_are_scaled_to_the_images(tmp_path):
    fx = write_h2o(tmp_path / "h2o", full_resolution_intrinsics=True)
    assert "1280 720" in (fx.cam4 / "cam_intrinsics.txt").read_text()
    _, fr = all_frames(H2OReader(), fx.root)
    np.testing.assert_allclose(fr[0].K, fx.K, atol=1e-9)
    assert fr[0].image_size == SIZE
    # 1280x720 -> 32x18 is a factor 1/40 with pixel centres at integers
    s = 1 / 40
    np.testing.assert_allclose(fr[0].K[[0, 1], [0, 1]], [635.2839 * s, 636.2520 * s], atol=1e-9)
    np.testing.assert_allclose(fr[0].K[:2, 2], [(636.6593 + 0.5) * s - 0.5, (366.8740 + 0.5) * s - 0.5], atol=1e-9)


def test_action_labels_become_clips_with_language(fx):
    (clip,) = list(H2OReader().clips(fx.root))
    assert (clip.start, clip.end, clip.language, clip.fps) == (1, 3, "pour milk", 30.0)
    assert clip.sequence.num_frames == 3
    (fx.cam4 / "action_label" / "000002.txt").write_text("36\n")
    clips = list(H2OReader().clips(fx.root))
    assert [(c.start, c.end, c.language) for c in clips] == [(1, 2, "pour milk"), (2, 3, "squeeze lotion")]


def test_missing_depth_frame_is_reported_and_frames_still_load(fx):
    (fx.cam4 / "depth" / "000001.png").unlink()
    reader = H2OReader()
    (p,) = reader.problems(fx.root)
    assert p.sequence == "subject1/h1/0" and p.severity == "error"
    assert "depth/ lacks frame(s) 000001.png" in p.message
    _, fr = all_frames(reader, fx.root)
    assert fr[0].depth is None and fr[1].depth is not None and fr[0].rgb is not None


def test_truncated_pose_file(fx):
    path = fx.cam4 / "hand_pose" / "000002.txt"
    path.write_text(" ".join(path.read_text().split()[:70]))
    reader = H2OReader()
    (p,) = reader.problems(fx.root)
    assert "000002.txt (70 numbers)" in p.message and "128" in p.message
    _, fr = all_frames(reader, fx.root)
    assert fr[0].hands["right"].valid and not fr[1].hands["right"].valid and not fr[1].hands["left"].valid


def test_malformed_and_missing_text_files_are_reported(fx):
    """Each text file read per frame: a bad number, a missing or unreadable file and a bad label become problems
    naming the file or frame; the frames without them carry no hands (camera pose) or background (label)."""
    (fx.cam4 / "cam_pose" / "000001.txt").unlink()
    (fx.cam4 / "hand_pose" / "000002.txt").write_text("1.0 0.5 oops\n")
    (fx.cam4 / "action_label" / "000001.txt").write_text("pour\n")
    (fx.cam4 / "action_label" / "000002.txt").unlink()
    (fx.cam4 / "action_label" / "000002.txt").mkdir()  # unreadable as a file
    reader = H2OReader()
    msgs = [p.message for p in reader.problems(fx.root)]
    assert any("cam_pose/ is missing or malformed for frame(s) 000001" in m for m in msgs), msgs
    assert any("000002.txt: not a list of numbers" in m and "oops" in m for m in msgs), msgs
    assert any("action_label/ file(s) 000001, 000002 do not hold one integer" in m for m in msgs), msgs
    (fx.cam4 / "action_label" / "000002.txt").rmdir()
    (fx.cam4 / "action_label" / "000001.txt").write_text(" 23 \n")  # whitespace around the number is fine
    msgs = [p.message for p in H2OReader().problems(fx.root)]
    assert any("action_label/ lacks frame(s) 000002: taken as background" in m for m in msgs), msgs
    (fx.cam4 / "cam_pose" / "000001.txt").mkdir()
    msgs = [p.message for p in H2OReader().problems(fx.root)]
    assert any("cam_pose/ is missing or malformed for frame(s) 000001" in m for m in msgs), msgs
    (clip,) = list(H2OReader().clips(fx.root))
    assert (clip.start, clip.end, clip.language) == (1, 2, "pour milk")
    (f,) = list(clip.frames())
    assert not f.hands["right"].valid and not f.hands["left"].valid  # no camera pose: no hands


def test_wrong_units_are_reported(fx):
    # depth written in metres (values 0..1) instead of millimetres
    write_png(fx.cam4 / "depth" / "000000.png", np.ones((SIZE[1], SIZE[0]), np.uint16))
    # keypoints in millimetres instead of metres
    path = fx.cam4 / "hand_pose" / "000001.txt"
    v = np.array(path.read_text().split(), float)
    v[65:] *= 1000
    path.write_text(" ".join(map(str, v)))
    probs = H2OReader().problems(fx.root)
    msgs = " | ".join(p.message for p in probs)
    assert "this looks like metres" in msgs and "(millimetres?)" in msgs
    # an 8-bit depth PNG is not depth
    write_png(fx.cam4 / "depth" / "000000.png", np.ones((SIZE[1], SIZE[0]), np.uint8))
    assert any("expected single-channel uint16 millimetres" in p.message for p in H2OReader().problems(fx.root))


def test_empty_and_broken_sequences_do_not_hide_the_good_one(fx, tmp_path):
    (tmp_path / "empty").mkdir()
    (p,) = H2OReader().problems(tmp_path / "empty")
    assert p.sequence is None and "no h2o sequence found" in p.message
    assert not H2OReader().can_read(tmp_path / "empty")
    # a second take whose cam4 has images but no hand poses
    broken = fx.root / "subject1" / "h1" / "1" / "cam4" / "rgb"
    broken.mkdir(parents=True)
    probs = H2OReader().problems(fx.root)
    assert [(p.sequence, "hand_pose is missing" in p.message) for p in probs] == [("subject1/h1/1", True)]
    assert [c.sequence.id for c in H2OReader().clips(fx.root / "subject1" / "h1" / "0")] == ["."]


def test_plugin_registers_and_detects(fx, unidex_registry):
    import unidex_sources.h2o as plugin

    reg = unidex_registry(plugin)
    assert reg.sources.names() == ["h2o"]
    from unidex_core.testing import check_source

    rt = check_source(reg.sources.get("h2o"))["round_trip"]  # the reader on its own synthetic writer's data
    assert rt["frames"] == 6 and rt["max_keypoint_error_m"] < TOL and rt["max_depth_error_m"] <= 0.0005 + 1e-6
    assert reg.detect_source(fx.root) == "h2o"
    assert reg.detect_source(fx.cam4.parent) == "h2o"


def test_synthetic_writer_round_trips(tmp_path):
    from unidex_core.synthetic import make_recording
    from unidex_sources.h2o.synthetic import write_synthetic

    rec = make_recording(frames=3, size=(32, 24), two_hands=True)
    root = write_synthetic(rec, tmp_path / "syn")
    reader = H2OReader()
    assert reader.problems(root) == []
    (clip,) = list(reader.clips(root))
    fr = list(clip.frames())
    assert len(fr) == 3 and clip.language == "grab cocoa"
    for f in fr:
        for side in ("left", "right"):
            assert np.abs(f.hands[side].keypoints - rec.keypoints[side][f.index]).max() < TOL
        assert np.abs(f.depth() - rec.depth[f.index]).max() <= 0.0005 + 1e-6
        np.testing.assert_array_equal(f.mask(), rec.hand_mask[f.index])
