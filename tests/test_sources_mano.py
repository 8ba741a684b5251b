"""The chumpy-free MANO layer on a fake MANO model with the real array shapes."""

from __future__ import annotations

import pickle
import sys

import numpy as np
import pytest

from optional_support import require_optional
from unidex_core.errors import InputError
from unidex_core.sources.mano import (
    ENV_MANO_DIR,
    MANO_URL,
    TIP_VERTICES,
    ManoLayer,
    ManoNotFoundError,
    axis_angle_to_matrix,
    load_mano_model,
    mano_layer,
    resolve_mano_dir,
)
from unidex_core.testing.fixtures.mano import PARENTS, fake_mano_arrays, rest_joints, write_fake_mano


@pytest.fixture(scope="module")
def mano_dir(tmp_path_factory):
    return write_fake_mano(tmp_path_factory.mktemp("mano"))


def test_official_style_pickle_needs_neither_chumpy_nor_scipy(mano_dir, monkeypatch):
    raw = (mano_dir / "MANO_RIGHT.pkl").read_bytes()
    assert b"chumpy.ch\nCh" in raw and b"scipy.sparse.csc\ncsc_matrix" in raw
    with pytest.raises((ModuleNotFoundError, AttributeError, pickle.UnpicklingError)):
        pickle.loads(raw, encoding="latin1")  # a plain unpickle would need chumpy
    # block both packages: the loader must not import them
    monkeypatch.setitem(sys.modules, "chumpy", None)
    monkeypatch.setitem(sys.modules, "scipy", None)
    monkeypatch.setitem(sys.modules, "scipy.sparse", None)
    model = load_mano_model("right", mano_dir)
    ref = fake_mano_arrays("right")
    assert model.shapedirs.shape == (778, 3, 10) and model.posedirs.shape == (778, 3, 135)
    np.testing.assert_array_equal(model.J_regressor, ref["J_regressor"])
    np.testing.assert_array_equal(model.shapedirs, ref["shapedirs"])
    assert model.parents.tolist() == list(PARENTS)
    assert model.faces.shape == (1538, 3)


def test_zero_pose_gives_regressed_template_joints(mano_dir):
    layer = mano_layer("right", mano_dir)
    out = layer(np.zeros(48), betas=np.zeros(10))
    m = layer.model
    np.testing.assert_allclose(out.joints, m.J_regressor @ m.v_template, atol=1e-12)
    np.testing.assert_allclose(out.joints, rest_joints(), atol=1e-12)
    # unified order: wrist, thumb (native 13-15), index (1-3), middle (4-6), ring (10-12), little (7-9)
    J = rest_joints()
    for unified, native in {0: 0, 1: 13, 3: 15, 5: 1, 7: 3, 9: 4, 13: 10, 15: 12, 17: 7, 19: 9}.items():
        np.testing.assert_allclose(out.keypoints[unified], J[native], atol=1e-12)
    np.testing.assert_allclose(out.T_params_wrist, np.block([[np.eye(3), J[0][:, None]], [np.zeros(3), 1]]), atol=1e-12)


def test_fingertips_are_the_tip_vertices(mano_dir):
    for side in ("right", "left"):
        layer = mano_layer(side, mano_dir)
        m = layer.model
        tips = list(TIP_VERTICES[side])
        betas = np.linspace(-1, 1, 10)
        rest = layer(np.zeros(48), betas=betas)
        v_shaped = m.v_template + m.shapedirs @ betas
        np.testing.assert_allclose(rest.keypoints[[4, 8, 12, 16, 20]], v_shaped[tips], atol=1e-12)
        pose = np.random.default_rng(3).normal(scale=0.4, size=(4, 48))
        posed = layer(pose, betas=betas, return_vertices=True)
        fast = layer(pose, betas=betas)
        np.testing.assert_allclose(posed.keypoints[:, [4, 8, 12, 16, 20]], posed.vertices[:, tips], atol=1e-12)
        np.testing.assert_allclose(fast.keypoints, posed.keypoints, atol=1e-12)
    assert TIP_VERTICES["left"][2] == 445 and TIP_VERTICES["right"][2] == 444


def test_global_orient_rotates_every_keypoint_about_the_wrist(mano_dir):
    layer = mano_layer("right", mano_dir)
    rng = np.random.default_rng(0)
    fingers, betas = rng.normal(scale=0.3, size=45), rng.normal(size=10)
    aa = np.array([0.3, -1.1, 0.7])
    R = axis_angle_to_matrix(aa)
    ref = layer(np.r_[np.zeros(3), fingers], betas=betas)
    rot = layer(np.r_[aa, fingers], betas=betas, trans=[0.1, -0.2, 0.5])
    w = ref.keypoints[0]
    np.testing.assert_allclose(rot.keypoints, (ref.keypoints - w) @ R.T + w + [0.1, -0.2, 0.5], atol=1e-12)
    np.testing.assert_allclose(rot.T_params_wrist[:3, :3], R, atol=1e-12)
    np.testing.assert_allclose(rot.T_params_wrist[:3, 3], rot.keypoints[0], atol=1e-12)
    # global_orient may come separately (smplx style)
    sep = layer(fingers, global_orient=aa, betas=betas, trans=[0.1, -0.2, 0.5])
    np.testing.assert_allclose(sep.keypoints, rot.keypoints, atol=1e-12)


def test_finger_joint_rotation_moves_only_its_chain(mano_dir):
    layer = mano_layer("right", mano_dir)
    pose = np.zeros(48)
    aa = np.array([0.0, 0.0, 0.9])
    pose[3:6] = aa  # native joint 1 = index MCP
    out = layer(pose)
    J = rest_joints()
    R = axis_angle_to_matrix(aa)
    np.testing.assert_allclose(out.joints[2], J[1] + R @ (J[2] - J[1]), atol=1e-12)
    np.testing.assert_allclose(out.joints[3], J[1] + R @ (J[3] - J[1]), atol=1e-12)
    others = [j for j in range(16) if j not in (2, 3)]
    np.testing.assert_allclose(out.joints[others], J[others], atol=1e-12)


def test_flat_hand_mean_pca_and_center_idx(mano_dir):
    m = load_mano_model("right", mano_dir)
    rng = np.random.default_rng(1)
    coeffs, go = rng.normal(scale=0.5, size=45), rng.normal(scale=0.5, size=3)
    full = ManoLayer(m)(np.r_[go, coeffs @ m.hands_components])
    pca = ManoLayer(m, use_pca=True, ncomps=45)(np.r_[go, coeffs])
    np.testing.assert_allclose(pca.keypoints, full.keypoints, atol=1e-10)
    # 15 components, as HOT3D uses: only the first 15 rows of the basis
    c15 = coeffs[:15]
    p15 = ManoLayer(m, use_pca=True, ncomps=15)(np.r_[go, c15])
    np.testing.assert_allclose(p15.keypoints, ManoLayer(m)(np.r_[go, c15 @ m.hands_components[:15]]).keypoints,
                               atol=1e-10)
    # flat_hand_mean=False adds the mean pose
    mean = ManoLayer(m, flat_hand_mean=False)(np.r_[go, coeffs])
    np.testing.assert_allclose(mean.keypoints, ManoLayer(m)(np.r_[go, coeffs + m.hands_mean]).keypoints, atol=1e-12)
    # center_idx=0: the wrist lands on trans
    c = ManoLayer(m, center_idx=0)(np.r_[go, coeffs], trans=[0.3, 0.2, 0.1], betas=rng.normal(size=10))
    np.testing.assert_allclose(c.keypoints[0], [0.3, 0.2, 0.1], atol=1e-12)
    np.testing.assert_allclose(c.T_params_wrist[:3, 3], [0.3, 0.2, 0.1], atol=1e-12)
    with pytest.raises(InputError, match="3 \\+ 15"):
        ManoLayer(m, use_pca=True, ncomps=15)(np.zeros(48))


def test_batch_shapes(mano_dir):
    layer = mano_layer("left", mano_dir)
    out = layer(np.zeros((2, 3, 48)), betas=np.zeros(10), trans=np.zeros((2, 3, 3)))
    assert out.keypoints.shape == (2, 3, 21, 3) and out.T_params_wrist.shape == (2, 3, 4, 4)


def test_missing_mano_folder_says_where_to_get_it(tmp_path, monkeypatch):
    monkeypatch.delenv(ENV_MANO_DIR, raising=False)
    with pytest.raises(ManoNotFoundError) as err:
        resolve_mano_dir(None)
    msg = str(err.value)
    assert MANO_URL in msg and "--mano-dir" in msg and ENV_MANO_DIR in msg and "licen" in msg
    with pytest.raises(ManoNotFoundError, match="no MANO_RIGHT.pkl"):
        resolve_mano_dir(tmp_path)
    write_fake_mano(tmp_path / "mano_v1_2" / "models", sides=("right",))
    monkeypatch.setenv(ENV_MANO_DIR, str(tmp_path / "mano_v1_2"))
    assert resolve_mano_dir() == tmp_path / "mano_v1_2" / "models"
    with pytest.raises(ManoNotFoundError, match="MANO_LEFT.pkl"):
        load_mano_model("left")


def test_corrupt_pickle_is_an_input_error(tmp_path):
    (tmp_path / "MANO_RIGHT.pkl").write_bytes(b"\x80\x02}q\x00(X\x01")
    with pytest.raises(InputError, match="not a readable MANO pickle"):
        load_mano_model("right", tmp_path)
    (tmp_path / "MANO_RIGHT.pkl").write_bytes(pickle.dumps({"v_template": np.zeros((778, 3))}, protocol=2))
    with pytest.raises(InputError, match="missing field"):
        load_mano_model("right", tmp_path)


@pytest.mark.parametrize("flat,pca", [(True, False), (False, True)])
def test_matches_smplx_when_installed(tmp_path, flat, pca):
    """Cross-check against smplx's MANO (an independent implementation) on the fake model."""
    smplx = require_optional("smplx", "smplx is not installed (the independent MANO cross-check)")
    torch = require_optional("torch", "torch is not installed (smplx runs on it)")
    sparse = require_optional("scipy.sparse", "scipy is not installed (smplx reads a sparse J_regressor)")
    from unidex_core.sources.mano import ManoModel

    rng = np.random.default_rng(5)
    for side in ("right", "left"):
        arrays = fake_mano_arrays(side)
        with open(tmp_path / f"MANO_{side.upper()}.pkl", "wb") as f:  # plain pickle: smplx cannot read chumpy
            pickle.dump({**arrays, "J_regressor": sparse.csc_matrix(arrays["J_regressor"])}, f)
        ref_layer = smplx.MANO(str(tmp_path), is_rhand=side == "right", use_pca=pca, num_pca_comps=12,
                               flat_hand_mean=flat)
        go, hp = rng.normal(scale=0.7, size=(4, 3)), rng.normal(scale=0.4, size=(4, 12 if pca else 45))
        be, tr = rng.normal(size=(4, 10)), rng.normal(scale=0.2, size=(4, 3))
        ref = ref_layer(global_orient=torch.tensor(go).float(), hand_pose=torch.tensor(hp).float(),
                        betas=torch.tensor(be).float(), transl=torch.tensor(tr).float(), return_verts=True)
        ours = ManoLayer(ManoModel.from_dict(arrays, side), use_pca=pca, ncomps=12, flat_hand_mean=flat)(
            np.c_[go, hp], betas=be, trans=tr, return_vertices=True)
        np.testing.assert_allclose(ours.joints, ref.joints.detach().numpy()[:, :16], atol=1e-6)
        np.testing.assert_allclose(ours.vertices, ref.vertices.detach().numpy(), atol=1e-6)
