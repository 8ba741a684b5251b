"""The source protocol in unidex_core.sources: keypoint order, data types, camera and wrist helpers."""

from __future__ import annotations

import numpy as np
import pytest

from unidex_core.errors import InputError, UnknownNameError
from unidex_core.geometry import make_transform, rotation_from_rpy, transform_points
from unidex_core.sources import (
    BONES,
    CV_FROM_GL,
    FINGER_KEYPOINTS,
    FINGERTIPS,
    KEYPOINT_NAMES,
    KEYPOINT_PARENTS,
    BaseSourceReader,
    Frame,
    HandObs,
    Sequence,
    SourceReader,
    bone_lengths,
    camera_cv_to_gl,
    camera_gl_to_cv,
    intrinsics_matrix,
    open_reader,
    points_gl_to_cv,
    reorder_keypoints,
    scale_intrinsics,
    walk_dirs,
    wrist_frame_from_keypoints,
)
from unidex_core.synthetic import human_hand_keypoints


def test_the_one_keypoint_order():
    assert len(KEYPOINT_NAMES) == 21 and KEYPOINT_NAMES[0] == "wrist"
    assert FINGERTIPS == (4, 8, 12, 16, 20)
    assert [KEYPOINT_NAMES[i] for i in FINGERTIPS] == [f"{f}_tip" for f in FINGER_KEYPOINTS]
    assert [v[0] for v in FINGER_KEYPOINTS.values()] == [1, 5, 9, 13, 17]
    assert len(BONES) == 20 and all(KEYPOINT_PARENTS[c] == p for p, c in BONES)
    # every finger chain hangs off the wrist
    assert [KEYPOINT_PARENTS[v[0]] for v in FINGER_KEYPOINTS.values()] == [0] * 5


def test_hand_obs_validates_and_missing_is_nan():
    with pytest.raises(InputError, match=r"\(21, 3\)"):
        HandObs(np.zeros((20, 3)), np.eye(4))
    m = HandObs.missing()
    assert not m.valid and np.isnan(m.keypoints).all() and np.isnan(m.T_world_hand).all()
    h = HandObs(np.arange(63.0).reshape(21, 3), np.eye(4))
    np.testing.assert_array_equal(h.fingertips, h.keypoints[[4, 8, 12, 16, 20]])


def test_frame_loads_lazily_and_lists_modalities():
    calls = []

    def rgb():
        calls.append(1)
        return np.zeros((2, 3, 3), np.uint8)

    f = Frame(0, 0.0, np.eye(4), np.eye(3), (3, 2), {"right": HandObs(np.zeros((21, 3)), np.eye(4))}, rgb=rgb)
    assert calls == [] and f.modalities == ("rgb", "hands")
    assert f.rgb().shape == (2, 3, 3) and calls == [1]
    assert not f.hand("left").valid
    with pytest.raises(UnknownNameError, match="did you mean 'left'"):
        f.hand("lefft")
    with pytest.raises(InputError, match="unknown side"):
        Frame(0, 0.0, np.eye(4), np.eye(3), (3, 2), {"middle": HandObs.missing()})


def test_scale_intrinsics_keeps_projections_consistent():
    K = intrinsics_matrix(600.0, 610.0, 639.5, 359.5)
    K2 = scale_intrinsics(K, (1280, 720), (320, 180))
    p = np.array([0.1, -0.05, 0.8])
    u = K @ p / p[2]
    u2 = K2 @ p / p[2]
    # pixel centres at integers: u -> (u + 0.5) s - 0.5
    np.testing.assert_allclose(u2[:2], (u[:2] + 0.5) * 0.25 - 0.5, atol=1e-12)
    np.testing.assert_allclose(K2[:2, 2], [159.5, 89.5])  # the centre stays the centre
    np.testing.assert_allclose(scale_intrinsics(K2, (320, 180), (1280, 720)), K, atol=1e-12)
    with pytest.raises(InputError):
        scale_intrinsics(K, (0, 720), (10, 10))


def test_opengl_opencv_camera_conversion():
    T_gl = make_transform(rotation_from_rpy([0.3, -0.2, 1.0]), [0.1, 0.2, 0.3])
    T_cv = camera_gl_to_cv(T_gl)
    np.testing.assert_allclose(camera_cv_to_gl(T_cv), T_gl, atol=1e-12)
    # a world point seen by both cameras: same place, y and z flipped
    p_w = np.array([[0.4, -0.1, 2.0]])
    p_gl = transform_points(np.linalg.inv(T_gl), p_w)
    p_cv = transform_points(np.linalg.inv(T_cv), p_w)
    np.testing.assert_allclose(points_gl_to_cv(p_gl), p_cv, atol=1e-12)
    np.testing.assert_array_equal(CV_FROM_GL @ CV_FROM_GL, np.eye(4))


@pytest.mark.parametrize("side", ["left", "right"])
def test_wrist_frame_from_keypoints_means_the_same_on_both_sides(side):
    T_world_hand = make_transform(rotation_from_rpy([0.4, -0.3, 0.9]), [0.1, 0.2, 0.5])
    kp = human_hand_keypoints(T_world_hand, 0.3, side)
    T = wrist_frame_from_keypoints(kp, side)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(T[:3, 3], kp[0])
    x, y, z = R.T
    # z along the fingers, x out of the palm: the fingertips curl toward +x
    assert np.dot(kp[9] - kp[0], z) > 0.05
    assert np.dot(kp[12] - kp[10], x) > 0
    # y towards the thumb on the right hand, towards the little finger on the left
    sign = 1 if side == "right" else -1
    assert sign * np.dot(kp[5] - kp[17], y) > 0
    # batched, and NaN in -> NaN out
    batch = np.stack([kp, np.full((21, 3), np.nan)])
    Tb = wrist_frame_from_keypoints(batch, side)
    np.testing.assert_allclose(Tb[0], T)
    assert np.isnan(Tb[1, :3]).all()


def test_bone_lengths_and_reorder():
    kp = np.random.default_rng(0).normal(size=(21, 3))
    bl = bone_lengths(kp)
    assert bl.shape == (20,)
    assert bl[0] == pytest.approx(np.linalg.norm(kp[1] - kp[0]))
    perm = np.random.default_rng(1).permutation(21)
    src = np.empty_like(kp)
    src[perm] = kp  # unified i lives at source index perm[i]
    np.testing.assert_array_equal(reorder_keypoints(src, perm), kp)
    with pytest.raises(InputError, match="21 distinct"):
        reorder_keypoints(src, [0] * 21)


class _Toy(BaseSourceReader):
    name = "toy"
    options = ("speed",)

    def can_read(self, root):
        return True

    def find_sequences(self, root):
        return [Sequence(self.relative_id(root, d), d, "toy") for d in sorted(root.iterdir())]

    def sequence_clips(self, seq):
        return iter(())

    def check_sequence(self, seq):
        if seq.id == "bad":
            raise ValueError("broken on purpose")
        return []


def test_base_reader_isolates_sequences_and_checks_options(tmp_path):
    assert isinstance(_Toy(), SourceReader)
    with pytest.raises(InputError, match=r"no option\(s\) \['colour'\]; valid options: speed"):
        _Toy(colour="red")
    _Toy(speed=None, mano_dir=None)  # unset options are ignored
    (tmp_path / "good").mkdir()
    (tmp_path / "bad").mkdir()
    probs = _Toy().problems(tmp_path)
    assert [(p.sequence, p.severity) for p in probs] == [("bad", "error")]
    assert "broken on purpose" in probs[0].message
    empty = tmp_path / "empty"
    (empty).mkdir()
    (p,) = _Toy().problems(empty / "nothing")
    assert p.sequence is None and "does not exist" in p.message
    assert [str(d.relative_to(tmp_path)) for d in walk_dirs(tmp_path, 1)] == [".", "bad", "empty", "good"]


def test_open_reader_goes_through_the_registry(unidex_registry):
    from unidex_core import hookimpl
    from unidex_core.specs import SourceSpec

    class Plugin:
        @hookimpl
        def register_sources(self, register):
            register(SourceSpec(name="toy", display_name="Toy", reader=f"{__name__}:_Toy"))

    unidex_registry(Plugin())
    assert isinstance(open_reader("toy"), _Toy)
    with pytest.raises(UnknownNameError, match="did you mean 'toy'"):
        open_reader("tyo")


def test_frame_image_loaders_read_late_and_say_none_for_missing_files(tmp_path):
    from unidex_core.sources.images import depth_loader, rgb_loader, write_png

    assert rgb_loader(None) is None and depth_loader(None, 1000.0, (4, 2)) is None  # no file: no loader
    mm = np.array([[0, 500], [1000, 2500]], dtype=np.uint16)  # 2x2 millimetres
    dpath = write_png(tmp_path / "d.png", mm)
    load = depth_loader(dpath, 1000.0, (4, 2))  # width 4, height 2: each column doubled
    assert load is not None
    np.testing.assert_array_equal(load(), np.array([[0, 0, 0.5, 0.5], [1, 1, 2.5, 2.5]], dtype=np.float32))
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    cpath = write_png(tmp_path / "c.png", rgb)
    load_rgb = rgb_loader(cpath)
    assert load_rgb is not None
    np.testing.assert_array_equal(load_rgb(), rgb)
    dpath.unlink()
    cpath.unlink()
    assert load() is None and load_rgb() is None  # gone by the time the frame's image is asked for


def test_subdirs_lists_sorted_folders_matching_a_pattern(tmp_path):
    import re

    from unidex_core.sources import subdirs

    for name in ("T2", "T10", "x", ".hidden"):
        (tmp_path / name).mkdir()
    (tmp_path / "T3").write_text("a file, not a folder")
    assert [p.name for p in subdirs(tmp_path)] == [".hidden", "T10", "T2", "x"]  # name order, hidden kept
    assert [p.name for p in subdirs(tmp_path, re.compile(r"^T\d+$"))] == ["T10", "T2"]
    assert subdirs(tmp_path / "missing") == [] and subdirs(tmp_path / "T3") == []
