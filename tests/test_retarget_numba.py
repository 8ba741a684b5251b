"""The compiled per-finger solver (``unidex_core.retarget._fingers_numba``, issue 16) against the torch path.

Two references: the torch implementation of the same projected LM (batched tensors, ``torch.linalg.solve``), and
the hand model's own forward kinematics (the whole-hand kernel, not the per-finger chains the compiled solver
walks), which must put the solved fingertips on reachable targets made from in-limit joint configurations.
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("numba", reason="the compiled solver needs numba (extra 'pointcloud')")

from unidex_core.retarget import RetargetConfig  # noqa: E402
from unidex_core.retarget.solver import Retargeter  # noqa: E402

HANDS = ("inspire", "allegro", "shadow", "leap", "xhand", "ability", "oymotion", "wuji")


@pytest.fixture(scope="module")
def registry():
    from unidex_core import registry as reg

    r = reg.build_registry(discover=True)
    missing = [h for h in HANDS if h not in set(r.hands.names())]
    if missing:
        pytest.skip(f"first-party hands not installed: {missing}")
    return r


def _tips(rt: Retargeter, q: np.ndarray) -> np.ndarray:
    """``(B, m, 3)`` fingertips of actuated joints ``q (B, n)`` by the hand model's whole-hand FK."""
    with torch.inference_mode():
        tips, _ = rt.model.tips_and_jacobian(torch.as_tensor(q, dtype=torch.float64))
    return tips.numpy()


def _problem(rt: Retargeter, seed: int, frames: int = 12):
    rng = np.random.default_rng(seed)
    lo, hi = rt.model.lower_ind, rt.model.upper_ind
    z = lo + (0.1 + 0.8 * rng.random((frames, len(lo)))) * (hi - lo)
    q = rt.model.expand(torch.as_tensor(z)).numpy()
    reach = _tips(rt, q)
    far = reach + rng.normal(0.0, 0.02, reach.shape)  # mostly unreachable: the bounds and the damping work
    q_prev = rt.model.expand(torch.as_tensor(lo + rng.random((frames, len(lo))) * (hi - lo))).numpy()
    return reach, far, q_prev


@pytest.mark.parametrize("hand", HANDS)
def test_compiled_solver_matches_the_torch_path(registry, hand):
    spec = registry.hands.get(hand)
    side = "left" if hand in ("shadow", "leap") else "right"
    rt = Retargeter(RetargetConfig(hand=spec, side=side))
    assert rt.model.finger_chains.decoupled and rt._compiled_fingers
    reach, far, q_prev = _problem(rt, seed=len(hand))
    got = {}
    for compiled in (True, False):
        rt._compiled_fingers = compiled
        cold = rt.solve_base(far, n_starts=4)
        warm = rt.solve_base(far, q_init=cold.q, q_prev=q_prev)  # one start, the temporal term on
        exact = rt.solve_base(reach, n_starts=4)
        got[compiled] = (cold, warm, exact)
    for a, b in zip(got[True], got[False], strict=True):
        # the same iteration with sums in another order: rounding, amplified along flat directions of the cost
        np.testing.assert_allclose(a.q, b.q, atol=2e-5)
        np.testing.assert_allclose(a.residual, b.residual, atol=1e-8)
        np.testing.assert_array_equal(a.converged, b.converged)
    # reachable targets are met: the whole-hand FK of the compiled solution lands on them
    exact = got[True][2]
    err = np.linalg.norm(_tips(rt, exact.q) - reach, axis=-1)
    assert err.max() < 5e-4, f"{hand}: compiled solution misses reachable targets by {err.max() * 1e3:.2f} mm"
    np.testing.assert_allclose(exact.residual, err, atol=1e-9)


def test_unidex_numba_0_takes_the_torch_path(registry, monkeypatch):
    monkeypatch.setenv("UNIDEX_NUMBA", "0")
    rt = Retargeter(RetargetConfig(hand=registry.hands.get("inspire"), side="right"))
    assert not rt._compiled_fingers
