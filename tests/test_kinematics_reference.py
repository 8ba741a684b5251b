"""The retargeting kernel against independent references (issue 14).

``HandModel.tips_and_jacobian`` / ``fingertips`` and the fused per-finger chains
(``kinematics/chains.py``) are compared, on every installed hand and side, with

* the numpy reference FK (``kinematics/numpy_fk.py``: a plain recursive walk of the URDF tree), and
* pytorch-kinematics built from the URDF text (``<mimic>`` is ignored there, so the expanded
  joint values are passed by name);

and their Jacobians with central finite differences of the reference FK. The coupled
(non-per-finger) Levenberg-Marquardt path of the retargeter is run on real hands and must reach
the same fingertips as the per-finger path on targets made by FK from known joints.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pk = pytest.importorskip("pytorch_kinematics")

from hands_support import FIRST_PARTY_DOF, hand_side_params, hands  # noqa: E402
from unidex_core.kinematics.model import HandModel  # noqa: E402
from unidex_core.kinematics.numpy_fk import fk_numpy  # noqa: E402
from unidex_core.specs import Offset  # noqa: E402
from unidex_core.testing.conformance import random_configurations  # noqa: E402

N = 32  # random configurations per hand side
TIP_TOL = 1e-6  # m
JAC_TOL = 1e-5  # m/rad
FD_STEP = 1e-6  # rad


def _model(spec, side) -> HandModel:
    """A fresh (uncached) model, so no test can leak state into another through the cache."""
    return HandModel(spec.urdf_info(side), spec.side(side).fingertip_links, name=f"{spec.name}/{side}")


def _q(spec, side, model, seed=0) -> np.ndarray:
    """``(N, n)`` in-limit configurations, mimic joints set from their masters, in the model's order."""
    from unidex_core import faas

    q = random_configurations(spec, side, N, seed=seed)  # FAAS joint order
    names = faas.faas_map(spec, side).joint_names
    order = [names.index(n) for n in model.joint_names]
    return q[:, order]


def _ref_tips(model, q) -> np.ndarray:
    """Numpy reference fingertips ``(B, m, 3)``; every joint (mimic included) passed explicitly."""
    return fk_numpy(model.info, {n: q[:, k] for k, n in enumerate(model.joint_names)}, model.tip_links, len(q))


def _pk_tips(urdf_path, model, q) -> np.ndarray:
    chain = pk.build_chain_from_urdf(open(urdf_path, "rb").read()).to(dtype=torch.float64)
    names = chain.get_joint_parameter_names()
    assert set(names) == set(model.joint_names)
    by_name = {n: torch.as_tensor(q[:, k]) for k, n in enumerate(model.joint_names)}
    out = chain.forward_kinematics(by_name)
    return np.stack([out[lk].get_matrix()[:, :3, 3].numpy() for lk in model.tip_links], axis=1)


def test_every_first_party_hand_side_is_checked():
    names = {s.name for s in hands()}
    missing = set(FIRST_PARTY_DOF) - names
    assert not missing, f"first-party hands not installed: {sorted(missing)}"
    assert sum(len(s.sides) for s in hands() if s.name in FIRST_PARTY_DOF) == 16


@pytest.mark.parametrize(("spec", "side"), hand_side_params())
def test_kernel_fingertips_match_numpy_reference_and_pytorch_kinematics(spec, side):
    model = _model(spec, side)
    q = _q(spec, side, model)
    assert np.all(q >= model.lower - 1e-12) and np.all(q <= model.upper + 1e-12)
    ref = _ref_tips(model, q)
    ext = _pk_tips(spec.urdf_info(side).path, model, q)
    # the two references agree with each other first (else neither is a reference)
    np.testing.assert_allclose(ext, ref, atol=TIP_TOL, rtol=0)
    tips, _ = model.tips_and_jacobian(torch.as_tensor(q, dtype=torch.float64))
    np.testing.assert_allclose(tips.numpy(), ref, atol=TIP_TOL, rtol=0)
    np.testing.assert_allclose(model.fingertips(q).numpy(), ref, atol=TIP_TOL, rtol=0)
    # and the tips move: a kernel returning the rest pose everywhere must not pass
    assert np.ptp(ref, axis=0).max() > 0.01


@pytest.mark.parametrize(("spec", "side"), hand_side_params())
def test_kernel_jacobian_matches_central_differences(spec, side):
    model = _model(spec, side)
    q = _q(spec, side, model, seed=1)[:8]
    _, J = model.tips_and_jacobian(torch.as_tensor(q, dtype=torch.float64))
    J = J.numpy()  # (B, m, 3, n)
    fd = np.zeros_like(J)
    for j in range(model.n_joints):
        dq = np.zeros(model.n_joints)
        dq[j] = FD_STEP
        fd[..., j] = (_ref_tips(model, q + dq) - _ref_tips(model, q - dq)) / (2 * FD_STEP)
    np.testing.assert_allclose(J, fd, atol=JAC_TOL, rtol=0)
    assert np.abs(fd).max() > 0.01


@pytest.mark.parametrize(("spec", "side"), hand_side_params())
def test_fused_finger_chains_match_the_reference(spec, side):
    """The per-finger chains take independent joints (mimic through the map) and return tips and d tip / d z."""
    model = _model(spec, side)
    ch = model.finger_chains
    if spec.name in FIRST_PARTY_DOF:
        assert ch.decoupled, "first-party hands decouple per finger (chains.py docstring)"
    if not ch.decoupled:
        pytest.skip(f"{spec.name}/{side} is coupled: the retargeter does not use the per-finger chains")
    q = _q(spec, side, model, seed=2)
    z = model.mimic.reduce(q)
    np.testing.assert_allclose(model.mimic.expand(z), q, atol=1e-12)  # random_configurations honours mimic
    B, k = z.shape

    def chains(zz):
        zp = np.concatenate([zz, np.zeros((len(zz), 1))], 1)[:, ch.zidx] * ch.zvalid  # (B, m, S)
        tips, J = ch.tips_and_jacobian(torch.as_tensor(zp.transpose(1, 0, 2), dtype=torch.float64))
        return tips.numpy().transpose(1, 0, 2), J.numpy().transpose(1, 0, 2, 3)  # (B, m, 3), (B, m, 3, S)

    tips, J = chains(z)
    np.testing.assert_allclose(tips, _ref_tips(model, q), atol=TIP_TOL, rtol=0)
    # Jacobian w.r.t. each finger's independent joints, by central differences of the reference FK
    for i in range(ch.m):
        for s in range(ch.S):
            if not ch.zvalid[i, s]:
                continue
            dz = np.zeros(k)
            dz[ch.zidx[i, s]] = FD_STEP
            plus = _ref_tips(model, model.mimic.expand(z + dz))[:, i]
            minus = _ref_tips(model, model.mimic.expand(z - dz))[:, i]
            np.testing.assert_allclose(J[:, i, :, s], (plus - minus) / (2 * FD_STEP), atol=JAC_TOL, rtol=0,
                                       err_msg=f"finger {i}, joint {model.mimic.independent[ch.zidx[i, s]]}")


# --- the coupled solver path on real hands ---------------------------------------------------------
@pytest.mark.parametrize(("spec", "side"), hand_side_params(first_party_only=True))
def test_coupled_solver_reaches_the_per_finger_fingertips(spec, side, monkeypatch):
    """``Retargeter.solve_base`` takes the per-finger solve when ``model.finger_chains.decoupled``; with the
    flag forced off on the solver's own model it runs the full coupled LM (``tips_and_jacobian`` over all
    joints). Targets come from the reference FK of known in-limit joints; both paths start 0.2 rad away
    from them (from the rest pose a few Shadow frames fall in local minima of 4-5 mm on both paths) and
    must reach the targets, and each other, within 1 mm."""
    from unidex_core.retarget import RetargetConfig

    rt = RetargetConfig(hand=spec, side=side, offset=Offset(), max_iters=60).build()
    model = rt.model
    assert model.finger_chains.decoupled
    q_true = _q(spec, side, model, seed=5)
    y = _ref_tips(model, q_true)  # targets from the independent FK
    rng = np.random.default_rng(3)
    z0 = np.clip(model.mimic.reduce(q_true) + rng.uniform(-0.2, 0.2, (len(q_true), model.n_independent)),
                 model.lower_ind, model.upper_ind)
    q0 = model.mimic.expand(z0)

    calls = {"kernel": 0, "chains": 0}
    kernel, chains = model.tips_and_jacobian, model.finger_chains.tips_and_jacobian

    def count(key, fn):
        def wrapped(*a, **kw):
            calls[key] += 1
            return fn(*a, **kw)
        return wrapped

    monkeypatch.setattr(model, "tips_and_jacobian", count("kernel", kernel))
    monkeypatch.setattr(model.finger_chains, "tips_and_jacobian", count("chains", chains))
    compiled_available = rt._compiled_fingers
    results = {}
    if compiled_available:  # the compiled per-finger LM walks the chains itself: neither torch kernel runs
        results["per-finger, compiled"] = rt.solve_base(y, q_init=q0)
        assert calls == {"kernel": 0, "chains": 0}, calls
    monkeypatch.setattr(rt, "_compiled_fingers", False)  # the torch per-finger LM
    results["per-finger"] = rt.solve_base(y, q_init=q0)
    assert calls == {"kernel": 0, "chains": 61}, calls
    monkeypatch.setattr(model.finger_chains, "decoupled", False)
    results["coupled"] = rt.solve_base(y, q_init=q0)
    assert calls == {"kernel": 61, "chains": 61}, f"the coupled path was not taken: {calls}"

    reached = {}
    for label, res in results.items():
        tips = _ref_tips(model, res.q)
        err = np.linalg.norm(tips - y, axis=-1)
        assert err.max() < 1e-3, f"{label}: worst fingertip {err.max() * 1e3:.2f} mm"
        np.testing.assert_allclose(err, res.residual, atol=1e-9)  # the solver's residual is the true one
        assert np.all(res.q >= model.lower - 1e-9) and np.all(res.q <= model.upper + 1e-9)
        m = model.mimic
        np.testing.assert_allclose(m.expand(m.reduce(res.q)), res.q, atol=1e-12)  # mimic exact
        reached[label] = tips
    assert np.linalg.norm(reached["per-finger"] - reached["coupled"], axis=-1).max() < 1e-3
    if compiled_available:
        assert np.linalg.norm(reached["per-finger, compiled"] - reached["per-finger"], axis=-1).max() < 1e-6
