"""The compiled per-batch moments of the episode statistics (issue 16) against numpy's and a float64 reference."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="the compiled moments need numba (extra 'pointcloud')")

from unidex_core.exchange._stats import RunningStats  # noqa: E402
from unidex_core.exchange.features import FeatureSpec  # noqa: E402


def _stats(batches, monkeypatch, numba: bool):
    monkeypatch.setenv("UNIDEX_NUMBA", "1" if numba else "0")
    rs = RunningStats(FeatureSpec("observation.pointcloud", "float32", (2000, 6)), "episode-7")
    for b in batches:
        rs.update(b)
    return rs.result()


def test_compiled_moments_equal_numpys_and_a_float64_reference(monkeypatch):
    rng = np.random.default_rng(11)
    batches = [rng.normal([0.1, -0.2, 0.7, 0.5, 0.5, 0.5], 0.3, (t, 2000, 6)).astype(np.float32) for t in (5, 3, 7)]
    got = _stats(batches, monkeypatch, numba=True)
    ref = _stats(batches, monkeypatch, numba=False)
    for key in ("min", "max", "count"):
        np.testing.assert_array_equal(got[key], ref[key])
    for key in ("mean", "std", "q01", "q50", "q99"):
        np.testing.assert_allclose(got[key], ref[key], rtol=1e-12, atol=1e-15)
    allx = np.concatenate(batches).reshape(-1, 6).astype(np.float64)
    np.testing.assert_allclose(got["mean"], allx.mean(0), rtol=1e-10)
    np.testing.assert_allclose(got["std"], allx.std(0), rtol=1e-9)


def test_a_non_finite_batch_takes_the_nan_aware_path(monkeypatch):
    rng = np.random.default_rng(12)
    b = rng.random((4, 2000, 6)).astype(np.float32)
    b[2, 17, 3] = np.nan
    got = _stats([b], monkeypatch, numba=True)
    ref = _stats([b], monkeypatch, numba=False)
    for key in ("min", "max", "mean", "std"):
        np.testing.assert_array_equal(got[key], ref[key])
    x = b.reshape(-1, 6).astype(np.float64)
    assert got["mean"][3] == pytest.approx(np.nanmean(x[:, 3]), rel=1e-12)
