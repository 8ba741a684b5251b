"""A prior sigma per tangent axis in ``calibrate_offset``: a tiny sigma holds that axis at the start even where the
fingertips pull it away (how the hold-all and hold-one rules of tools/hot3d_offsets.py keep axes the HOT3D sample
does not determine), the other axes still fit. Fingertips from Inspire's own forward kinematics at a known offset
(Inspire's one- and two-joint fingers determine every axis), 2 mm noise."""

from __future__ import annotations

import numpy as np
import pytest

from unidex_core.retarget.calibrate import AXES, prior_vector


def test_prior_vector_forms():
    np.testing.assert_array_equal(prior_vector((0.01, 0.1)), [0.01] * 3 + [0.1] * 3)
    np.testing.assert_array_equal(prior_vector([1, 2, 3, 4, 5, 6]), [1, 2, 3, 4, 5, 6])
    assert np.isinf(prior_vector((np.inf, np.inf))).all()
    for bad in [(0.01,), (0.01, 0.1, 0.2), (0.0, 0.1), (0.01, -1.0)]:
        with pytest.raises(ValueError, match=r"\(sigma_xyz, sigma_rot\) or 6 positive values"):
            prior_vector(bad)


@pytest.fixture(scope="module")
def inspire():
    pytest.importorskip("torch")
    from unidex_core import registry as reg_mod

    reg = reg_mod.build_registry(discover=True)
    if "inspire" not in reg.hands.names():
        pytest.skip("needs the inspire hand plugin installed (make test installs it)")
    prev = reg_mod.set_registry(reg)
    yield reg.hands.get("inspire")
    reg_mod.set_registry(prev)


def _fk_tips(rt, n=30, seed=0, noise=0.002):
    """World fingertips ``(n, m, 3)`` of smooth in-range joint motion through random wrist poses ``(n, 4, 4)``."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    m = rt.model
    lo, hi = m.lower_ind, m.upper_ind
    t = np.linspace(0, 1, n)[:, None]
    z = lo + (hi - lo) * (0.5 + 0.4 * np.sin(2 * np.pi * rng.uniform(0.7, 2.0, len(lo)) * t
                                             + rng.uniform(0, 2 * np.pi, len(lo))))
    p = m.fingertips(m.mimic.expand(z)).numpy()
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = rng.normal(0, 0.3, (n, 3))
    Tb = T @ rt.config.resolved_offset().matrix()
    x = np.einsum("fij,fnj->fni", Tb[:, :3, :3], p) + Tb[:, None, :3, 3]
    return x + rng.normal(0, noise, x.shape), T


def test_held_axis_stays_at_the_start_and_the_rest_fit(inspire):
    from unidex_core.retarget import RetargetConfig, calibrate_offset
    from unidex_core.retarget.calibrate import DEFAULT_PRIOR_SIGMA
    from unidex_core.specs import Offset

    truth = inspire.resolve_offset("right", None)
    rt = RetargetConfig(hand=inspire, side="right", offset=truth).build()
    tips, T = _fk_tips(rt)
    start = Offset(xyz=(truth.xyz[0] + 0.01, truth.xyz[1], truth.xyz[2]), rpy=truth.rpy)  # 1 cm off in x
    free = calibrate_offset(rt, tips, T, initial=start)
    assert abs(free.T[0, 3] - truth.xyz[0]) < 3e-3, free.T[:3, 3]  # the data pull x back to the truth
    sig = prior_vector(DEFAULT_PRIOR_SIGMA)
    sig[AXES.index("x")] = 1e-6
    held = calibrate_offset(rt, tips, T, initial=start, prior_sigma=tuple(sig))
    assert abs(held.T[0, 3] - start.xyz[0]) < 1e-5, held.T[:3, 3]  # held at the start, against the data
    # its sigma is the prior's, so it reads as not determined by the data; the other axes are
    assert held.uncertainty[AXES.index("x")] < 2e-6
    assert [a for a, d in zip(AXES, held.determined, strict=True) if not d] == ["x"]
    # the free axes still fit; they absorb part of the held 1 cm, so the fit is worse than the free one's
    assert held.residual_after_mm < held.residual_before_mm
    assert held.residual_after_mm > free.residual_after_mm
