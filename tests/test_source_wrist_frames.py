"""The wrist frames of TACO, H2O and HOT3D pinned to their documented formulas with hand-computed numbers.

The formulas (``shared/docs/research/official_unidex.md`` §3.0-3.4 and the readers' docstrings):

* H2O: ``x = n(J5 - J0)``, ``y' = n(J17 - J0)``, ``z = n(x cross y')``, ``y = z cross x``; ``R = [x y z]``
  (columns), origin ``J0``. Official code works in the OpenGL camera frame (``M = diag(1, -1, -1)`` on the
  left), which commutes with the formula (M is a rotation), so the world frame is ``R_wc @ R_cam``.
* TACO: ``x = n(mean(J8, J11, J14) - J0)``, ``z = n(x cross (J11 - J8))``, ``y = n(z cross x)``, origin ``J0``
  (manopth order: J8 index tip, J11 middle DIP, J14 ring PIP, reproduced as released).
* HOT3D: ``R = (inv(T_cam) T_wrist)[:3, :3]`` in the camera, i.e. ``T_world_hand = T_wrist`` in the world;
  our reader takes ``T_wrist`` from UmeTrack's ``wrist_xform`` (``t_xyz`` metres, ``q_wxyz``) as stored.

Every expected matrix below is written out by hand from those formulas (derivations in the comments),
never computed by the code under test.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

TOL = 1e-9


def _other_joints(j0, seed):
    """``(21, 3)`` keypoints: joint 0 at ``j0`` and the rest scattered within 10 cm (the tests set the ones the
    formula uses; the others are distinct so that reading the wrong joint changes the result)."""
    rng = np.random.default_rng(seed)
    return np.asarray(j0, float) + rng.uniform(-0.1, 0.1, (21, 3)) * (np.arange(21) > 0)[:, None]


# --- the one Gram-Schmidt owner every keypoint wrist frame uses -----------------------------------------
# primary (0, 0, 2) -> first axis (0, 0, 1); secondary (1, 0, 1) minus its part along it = (1, 0, 0) -> second axis;
# the third by the right-hand rule: xy: z = x cross y = (0, 0, 1) cross (1, 0, 0) = (0, 1, 0);
# xz: y = z cross x = (1, 0, 0) cross (0, 0, 1) = (0, -1, 0); zx: y = z cross x = (0, 0, 1) cross (1, 0, 0) = (0, 1, 0);
# yx: z = x cross y = (1, 0, 0) cross (0, 0, 1) = (0, -1, 0).  Columns of R are the frame's x, y, z.
@pytest.mark.parametrize("axes, x, y, z", [
    ("xy", (0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ("xz", (0, 0, 1), (0, -1, 0), (1, 0, 0)),
    ("zx", (1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ("yx", (1, 0, 0), (0, 0, 1), (0, -1, 0)),
])
def test_frame_from_directions_by_hand(axes, x, y, z):
    from unidex_core.geometry import frame_from_directions

    T = frame_from_directions((1.0, 2.0, 3.0), (0.0, 0.0, 2.0), (1.0, 0.0, 1.0), axes=axes)
    np.testing.assert_allclose(T[:3, :3], np.array([x, y, z], float).T, atol=1e-15)
    np.testing.assert_array_equal(T[:3, 3], (1.0, 2.0, 3.0))
    np.testing.assert_array_equal(T[3], (0, 0, 0, 1))


def test_frame_from_directions_degenerate_and_bad_axes():
    from unidex_core.errors import InputError
    from unidex_core.geometry import frame_from_directions

    # parallel directions, a NaN secondary: x (along the primary) stands, y and z are NaN, not made up
    T = frame_from_directions(np.zeros((2, 3)), [[1.0, 0, 0], [0, 1.0, 0]], [[2.0, 0, 0], [np.nan, 0, 0]])
    np.testing.assert_array_equal(T[:, :3, 0], [[1, 0, 0], [0, 1, 0]])
    assert np.isnan(T[:, :3, 1:3]).all()
    assert np.isnan(frame_from_directions(np.zeros(3), np.zeros(3), (0, 1.0, 0))[:3, :3]).all()  # zero primary
    with pytest.raises(InputError, match="valid: two distinct letters of xyz"):
        frame_from_directions(np.zeros(3), (1.0, 0, 0), (0, 1.0, 0), axes="xx")


# --- H2O ----------------------------------------------------------------------------------------------
# camera-frame keypoints: J5 - J0 = (0.06, 0.08, 0) -> x = (0.6, 0.8, 0)
# J17 - J0 = (0.03, 0.04, 0.07) = 0.05 x + 0.07 e_z (not orthogonal to x: exercises the Gram-Schmidt step)
# z = n(x cross e_z) = n((0.8, -0.6, 0)) = (0.8, -0.6, 0);  y = z cross x = (0, 0, 0.64 + 0.36) = (0, 0, 1)
H2O_J0 = (0.1, 0.0, 0.5)
R_H2O_CAM = np.array([[0.6, 0.0, 0.8],
                      [0.8, 0.0, -0.6],
                      [0.0, 1.0, 0.0]])
# camera pose: R_wc = Rz(+90 deg) = [[0, -1, 0], [1, 0, 0], [0, 0, 1]], t_wc = (1, 2, 3)
# R_world = R_wc @ R_cam: row 0 = -(row 1 of R_cam), row 1 = row 0 of R_cam, row 2 = row 2 of R_cam
R_H2O_WORLD = np.array([[-0.8, 0.0, 0.6],
                        [0.6, 0.0, 0.8],
                        [0.0, 1.0, 0.0]])
# t_world = R_wc @ J0 + t_wc = (-0.0, 0.1, 0.5) + (1, 2, 3)
T_H2O_WORLD = (1.0, 2.1, 3.5)


def _h2o_keypoints(j0):
    kp = _other_joints(j0, seed=1)
    kp[5] = np.asarray(j0) + (0.06, 0.08, 0.0)
    kp[17] = np.asarray(j0) + (0.03, 0.04, 0.07)
    return kp


def test_h2o_wrist_frame_formula_by_hand():
    pytest.importorskip("unidex_sources.h2o", reason="the unidex-sources-h2o plugin is not importable")
    from unidex_sources.h2o.reader import h2o_wrist_frame

    T = h2o_wrist_frame(_h2o_keypoints(H2O_J0))
    np.testing.assert_allclose(T[:3, :3], R_H2O_CAM, atol=TOL)
    np.testing.assert_allclose(T[:3, 3], H2O_J0, atol=TOL)
    np.testing.assert_allclose(T[3], [0, 0, 0, 1], atol=0)


def test_h2o_reader_wrist_frame_by_hand(tmp_path):
    """Through the reader: a camera-frame ``hand_pose`` line and a ``cam_pose`` file written here by hand."""
    pytest.importorskip("unidex_sources.h2o", reason="the unidex-sources-h2o plugin is not importable")
    from unidex_core.sources.inspect import sequence_frames
    from unidex_sources.h2o.reader import H2OReader
    from unidex_sources.h2o.synthetic import write_h2o

    fx = write_h2o(tmp_path / "h2o")
    T_world_camera = np.array([[0.0, -1.0, 0.0, 1.0],
                     [1.0, 0.0, 0.0, 2.0],
                     [0.0, 0.0, 1.0, 3.0],
                     [0.0, 0.0, 0.0, 1.0]])
    right_j0 = H2O_J0
    left_j0 = (-0.1, 0.05, 0.6)  # same directions, other origin: same rotation (one formula for both sides)
    line = [1.0, *_h2o_keypoints(left_j0).ravel(), 1.0, *_h2o_keypoints(right_j0).ravel()]
    (fx.cam4 / "hand_pose" / "000001.txt").write_text(" ".join(repr(float(v)) for v in line) + "\n")
    (fx.cam4 / "cam_pose" / "000001.txt").write_text(" ".join(repr(float(v)) for v in T_world_camera.ravel()) + "\n")
    reader = H2OReader()
    (seq,) = reader.sequences(fx.root)
    (f,) = [f for f in sequence_frames(reader, seq) if f.index == 1]
    np.testing.assert_allclose(f.hands["right"].T_world_hand[:3, :3], R_H2O_WORLD, atol=TOL)
    np.testing.assert_allclose(f.hands["right"].T_world_hand[:3, 3], T_H2O_WORLD, atol=TOL)
    np.testing.assert_allclose(f.hands["left"].T_world_hand[:3, :3], R_H2O_WORLD, atol=TOL)
    # left t_world = R_wc @ (-0.1, 0.05, 0.6) + (1, 2, 3) = (-0.05, -0.1, 0.6) + (1, 2, 3)
    np.testing.assert_allclose(f.hands["left"].T_world_hand[:3, 3], (0.95, 1.9, 3.6), atol=TOL)


# --- TACO ---------------------------------------------------------------------------------------------
# J0 = (0.1, 0.2, 0.3); mean(J8, J11, J14) - J0 = (0, 0.06, 0.08) -> x = (0, 0.6, 0.8)
# J11 - J8 = (0.02, 0.03, 0.04) = 0.05 x + 0.02 e_x, so x cross (J11 - J8) = 0.02 (x cross e_x) = 0.02 (0, 0.8, -0.6)
# z = (0, 0.8, -0.6);  y = n(z cross x) = (0.8 * 0.8 + 0.6 * 0.6, 0, 0) = (1, 0, 0)
TACO_J0 = (0.1, 0.2, 0.3)
TACO_J8, TACO_J11, TACO_J14 = (0.09, 0.25, 0.37), (0.11, 0.28, 0.41), (0.10, 0.25, 0.36)  # mean (0.1, 0.26, 0.38)
R_TACO = np.array([[0.0, 1.0, 0.0],
                   [0.6, 0.0, 0.8],
                   [0.8, 0.0, -0.6]])


def documented_taco_wrist(kp) -> np.ndarray:
    """The TACO formula of official_unidex.md §3.0, written here from the text (not the reader's function)."""
    kp = np.asarray(kp, float)
    x = kp[[8, 11, 14]].mean(0) - kp[0]
    x /= np.linalg.norm(x)
    z = np.cross(x, kp[11] - kp[8])
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, kp[0]
    return T


def _taco_keypoints():
    kp = _other_joints(TACO_J0, seed=2)
    kp[8], kp[11], kp[14] = TACO_J8, TACO_J11, TACO_J14
    return kp


def test_taco_wrist_frame_formula_by_hand():
    pytest.importorskip("unidex_sources.taco", reason="the unidex-sources-taco plugin is not importable")
    from unidex_sources.taco.reader import taco_wrist_frame

    kp = _taco_keypoints()
    np.testing.assert_allclose(documented_taco_wrist(kp)[:3, :3], R_TACO, atol=TOL)  # the reference itself
    T = taco_wrist_frame(kp)
    np.testing.assert_allclose(T[:3, :3], R_TACO, atol=TOL)
    np.testing.assert_allclose(T[:3, 3], TACO_J0, atol=TOL)
    # batched input gives the same per frame
    Tb = taco_wrist_frame(np.stack([kp, kp + 1.0]))
    np.testing.assert_allclose(Tb[1, :3, :3], R_TACO, atol=TOL)
    np.testing.assert_allclose(Tb[1, :3, 3], np.add(TACO_J0, 1.0), atol=TOL)


def test_taco_reader_wrist_follows_the_documented_formula(tmp_path):
    """The reader's wrists on the MANO fixture equal the documented formula applied to the reader's keypoints."""
    pytest.importorskip("unidex_sources.taco", reason="the unidex-sources-taco plugin is not importable")
    from unidex_sources.taco.reader import TacoReader
    from unidex_sources.taco.synthetic import write_taco

    fx = write_taco(tmp_path / "taco")
    reader = TacoReader(mano_dir=fx.mano_dir)
    n = 0
    for clip in reader.clips(fx.root):
        for f in clip.frames():
            for h in f.hands.values():
                if h.valid:
                    np.testing.assert_allclose(h.T_world_hand, documented_taco_wrist(h.keypoints), atol=1e-9)
                    n += 1
    assert n >= 4


# --- HOT3D --------------------------------------------------------------------------------------------
# q_wxyz = (0.5, 0.5, 0.5, -0.5): R = [[1-2(y²+z²), 2(xy-wz), 2(xz+wy)],
#                                      [2(xy+wz), 1-2(x²+z²), 2(yz-wx)],
#                                      [2(xz-wy), 2(yz+wx), 1-2(x²+y²)]]
#   = [[1-1, 2(0.25+0.25), 2(-0.25+0.25)], [2(0.25-0.25), 1-1, 2(-0.25-0.25)], [2(-0.25-0.25), 2(-0.25+0.25), 1-1]]
# (read as xyzw, or transposed, it would differ)
HOT3D_Q_WXYZ = (0.5, 0.5, 0.5, -0.5)
R_HOT3D = np.array([[0.0, 1.0, 0.0],
                    [0.0, 0.0, -1.0],
                    [-1.0, 0.0, 0.0]])
# 90 deg about x: q = (cos 45, sin 45, 0, 0) -> [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
HOT3D_Q2_WXYZ = (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0)
R_HOT3D_2 = np.array([[1.0, 0.0, 0.0],
                      [0.0, 0.0, -1.0],
                      [0.0, 1.0, 0.0]])


def test_hot3d_wrist_is_the_stored_wrist_xform_by_hand(tmp_path):
    pytest.importorskip("unidex_sources.hot3d", reason="the unidex-sources-hot3d plugin is not importable")
    from unidex_core.sources.inspect import sequence_frames
    from unidex_sources.hot3d.reader import Hot3DReader
    from unidex_sources.hot3d.synthetic import write_hot3d

    fx = write_hot3d(tmp_path / "hot3d")
    path = next((fx.root).rglob("umetrack_hand_pose_trajectory.jsonl"))
    lines = [json.loads(s) for s in path.read_text().splitlines() if s.strip()]
    lines[0]["hand_poses"]["1"]["wrist_xform"] = {"t_xyz": [0.1, -0.2, 0.3], "q_wxyz": list(HOT3D_Q_WXYZ)}
    # a non-unit quaternion (2x) must give the same rotation
    lines[0]["hand_poses"]["0"]["wrist_xform"] = {"t_xyz": [-0.4, 0.5, 0.6],
                                                  "q_wxyz": [2 * v for v in HOT3D_Q2_WXYZ]}
    path.write_text("\n".join(json.dumps(s) for s in lines) + "\n")
    reader = Hot3DReader()
    (seq,) = reader.sequences(fx.root)
    f = sequence_frames(reader, seq)[0]
    right, left = f.hands["right"].T_world_hand, f.hands["left"].T_world_hand
    np.testing.assert_allclose(right[:3, :3], R_HOT3D, atol=TOL)
    np.testing.assert_allclose(right[:3, 3], (0.1, -0.2, 0.3), atol=TOL)
    np.testing.assert_allclose(left[:3, :3], R_HOT3D_2, atol=TOL)
    np.testing.assert_allclose(left[:3, 3], (-0.4, 0.5, 0.6), atol=TOL)
    # the keypoints hang on that wrist: keypoint 0 is the wrist origin
    np.testing.assert_allclose(f.hands["right"].keypoints[0], (0.1, -0.2, 0.3), atol=1e-6)
