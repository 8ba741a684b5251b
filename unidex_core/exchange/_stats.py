"""Per-episode and aggregated feature statistics in LeRobot's ``stats`` layout.

LeRobot (0.4.4 and 0.6.x) stores, per feature, ``min, max, mean, std, count, q01, q10, q50, q90,
q99``. Statistics are per channel: a feature of shape ``(..., C)`` is reduced over frames and every
axis but the last (a point cloud ``(N, 6)`` gives 6 values), a ``(1,)`` scalar gives one value.
``count`` is the number of frames. ``min``/``max`` keep the feature's kind (bool, int, float); the
other statistics are float64.

Differences from LeRobot, on purpose:

- NaN-aware: NaN entries (a missing hand's residuals) are ignored; a channel with no finite value
  in an episode gets NaN statistics there and no weight in the aggregate.
- Streaming: one pass, bounded memory. Moments are float64 (per batch sums, merged with Chan's
  parallel update);
  quantiles are exact up to ``QUANTILE_SAMPLES`` rows per channel and beyond that come from a
  uniform random subsample of rows (bottom-k priorities, seeded per episode, so reruns give the
  same numbers). LeRobot itself estimates quantiles from 5000-bin histograms.
- Aggregation across episodes follows LeRobot's ``aggregate_stats`` formulas (count-weighted mean,
  parallel variance, count-weighted quantiles), folded one episode at a time.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Mapping

import numpy as np

from unidex_core.exchange.features import FeatureSpec

__all__ = ["QUANTILES", "QUANTILE_KEYS", "STAT_KEYS", "QUANTILE_SAMPLES", "RunningStats", "StatsAggregate",
           "stats_to_json", "stats_from_json"]

QUANTILES: tuple[float, ...] = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS: tuple[str, ...] = tuple(f"q{int(round(q * 100)):02d}" for q in QUANTILES)
STAT_KEYS: tuple[str, ...] = ("min", "max", "mean", "std", "count") + QUANTILE_KEYS
QUANTILE_SAMPLES = 1 << 16


def _seed(text: str) -> int:
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little")


def _kind_cast(values: np.ndarray, spec: FeatureSpec) -> np.ndarray:
    """min/max in the feature's kind, as LeRobot writes them (bool stays bool, ints int64)."""
    kind = spec.np_dtype.kind
    if kind == "b":
        return values.astype(bool)
    if kind in "iu":
        return values.astype(np.int64)
    return values.astype(np.float64)


class RunningStats:
    """Streaming statistics of one feature over one episode.

    Args:
        spec: the feature.
        seed_text: seeds the quantile subsample (use the episode key: reruns give equal stats).
    """

    def __init__(self, spec: FeatureSpec, seed_text: str = "", quantile_samples: int = QUANTILE_SAMPLES):
        self.spec = spec
        self.channels = spec.shape[-1]
        self.frames = 0
        c = self.channels
        self._n = np.zeros(c)
        self._mean = np.zeros(c)
        self._m2 = np.zeros(c)
        self._min = np.full(c, np.nan)
        self._max = np.full(c, np.nan)
        self._k = int(quantile_samples)
        self._rng = np.random.default_rng(_seed(f"{spec.name}|{seed_text}"))
        self._res_rows = np.empty((0, c))
        self._res_pri = np.empty(0)

    def update(self, batch: np.ndarray) -> None:
        """Add frames: ``batch`` (T, *spec.shape)."""
        t = int(batch.shape[0])
        if t == 0:
            return
        self.frames += t
        x = np.asarray(batch).reshape(-1, self.channels)
        if x.dtype.kind == "f":
            finite = np.isfinite(x)
            all_finite = bool(finite.all())
        else:
            all_finite = True
        if all_finite:  # fast path: one pass per moment, float64 accumulators
            nb = np.full(self.channels, float(x.shape[0]))
            s1 = x.sum(axis=0, dtype=np.float64)
            mb = s1 / nb
            s2 = np.einsum("ij,ij->j", x, x, dtype=np.float64) if x.dtype.kind == "f" else \
                (x.astype(np.float64) ** 2).sum(axis=0)
            m2b = np.maximum(s2 - s1 * mb, 0.0)
            bmin, bmax = x.min(axis=0).astype(np.float64), x.max(axis=0).astype(np.float64)
        else:
            x64 = x.astype(np.float64)
            nb = finite.sum(axis=0).astype(np.float64)
            xz = np.where(finite, x64, 0.0)
            with np.errstate(invalid="ignore", divide="ignore"):
                mb = np.where(nb > 0, xz.sum(axis=0) / np.maximum(nb, 1), 0.0)
            m2b = (np.where(finite, x64 - mb, 0.0) ** 2).sum(axis=0)
            bmin, bmax = np.fmin.reduce(x64, axis=0), np.fmax.reduce(x64, axis=0)
        n = self._n + nb
        delta = mb - self._mean
        safe = np.maximum(n, 1)
        self._mean = np.where(n > 0, self._mean + delta * (nb / safe), 0.0)
        self._m2 = self._m2 + m2b + delta**2 * self._n * nb / safe
        self._n = n
        self._min = np.fmin(self._min, bmin)
        self._max = np.fmax(self._max, bmax)
        # bottom-k priority sample of rows (uniform without replacement): only rows whose priority
        # beats the current k-th smallest can enter, so a full sample costs little per batch
        pri = self._rng.random(x.shape[0])
        if self._res_pri.shape[0] >= self._k:
            cand = np.flatnonzero(pri < self._res_pri.max())
            x, pri = x[cand], pri[cand]
        if pri.shape[0]:
            rows = np.concatenate([self._res_rows, x.astype(np.float64)])
            pris = np.concatenate([self._res_pri, pri])
            if pris.shape[0] > self._k:
                keep = np.argpartition(pris, self._k - 1)[: self._k]
                rows, pris = rows[keep], pris[keep]
            self._res_rows, self._res_pri = rows, pris

    def result(self) -> dict[str, np.ndarray]:
        """The episode's statistics: arrays of shape (C,), ``count`` (1,)."""
        with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            has = self._n > 0
            mean = np.where(has, self._mean, np.nan)
            std = np.where(has, np.sqrt(np.maximum(self._m2 / np.maximum(self._n, 1), 0.0)), np.nan)
            qs = nan_quantiles(self._res_rows, QUANTILES, self.channels)
        out = {
            "min": _kind_cast(self._min, self.spec) if has.all() else self._min.copy(),
            "max": _kind_cast(self._max, self.spec) if has.all() else self._max.copy(),
            "mean": mean,
            "std": std,
            "count": np.array([self.frames], dtype=np.int64),
        }
        for key, q in zip(QUANTILE_KEYS, qs):
            out[key] = np.asarray(q, dtype=np.float64)
        return out


def nan_quantiles(rows: np.ndarray, quantiles, channels: int) -> np.ndarray:
    """Per-column quantiles ignoring NaN (numpy's "linear" method), vectorised: (len(q), C)."""
    out = np.full((len(quantiles), channels), np.nan)
    if rows.shape[0] == 0:
        return out
    srt = np.sort(rows, axis=0)  # NaN sort last
    cnt = np.isfinite(srt).sum(axis=0)
    has = cnt > 0
    cols = np.arange(channels)
    for j, q in enumerate(quantiles):
        pos = q * np.maximum(cnt - 1, 0)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, np.maximum(cnt - 1, 0))
        a, b = srt[lo, cols], srt[hi, cols]
        out[j] = np.where(has, a + (pos - lo) * (b - a), np.nan)
    return out


def episode_stats_for_indices(spec: FeatureSpec, values: np.ndarray, seed_text: str) -> dict[str, np.ndarray]:
    """Statistics of a bookkeeping column (timestamp, frame_index ...) given all its values (T,)."""
    rs = RunningStats(spec, seed_text)
    rs.update(values.reshape(-1, 1))
    return rs.result()


class StatsAggregate:
    """Dataset statistics, folded one episode at a time (LeRobot's ``aggregate_stats`` formulas).

    NaN channels of an episode get zero weight; a channel never finite stays NaN.
    """

    def __init__(self, specs: Mapping[str, FeatureSpec]):
        self.specs = dict(specs)
        self._state: dict[str, dict[str, np.ndarray]] = {}

    def add(self, ep: Mapping[str, Mapping[str, np.ndarray]]) -> None:
        for name, st in ep.items():
            if name not in self.specs:
                continue
            cnt = float(np.asarray(st["count"]).reshape(-1)[0])
            mean_e = np.asarray(st["mean"], dtype=np.float64)
            w_e = np.where(np.isfinite(mean_e), cnt, 0.0)
            mean_e = np.where(w_e > 0, mean_e, 0.0)
            var_e = np.where(w_e > 0, np.asarray(st["std"], dtype=np.float64) ** 2, 0.0)
            mn = np.asarray(st["min"], dtype=np.float64)
            mx = np.asarray(st["max"], dtype=np.float64)
            q_e = {k: np.where(w_e > 0, np.asarray(st[k], dtype=np.float64), 0.0) for k in QUANTILE_KEYS}
            s = self._state.get(name)
            if s is None:
                s = self._state[name] = {
                    "w": np.zeros_like(mean_e), "mean": np.zeros_like(mean_e), "var": np.zeros_like(mean_e),
                    "min": np.full_like(mean_e, np.nan), "max": np.full_like(mean_e, np.nan),
                    "count": np.zeros(1, dtype=np.int64), **{k: np.zeros_like(mean_e) for k in QUANTILE_KEYS},
                }
            w = s["w"] + w_e
            safe = np.maximum(w, 1e-300)
            mean = np.where(w > 0, (s["w"] * s["mean"] + w_e * mean_e) / safe, 0.0)
            var = np.where(
                w > 0,
                (s["w"] * (s["var"] + (s["mean"] - mean) ** 2) + w_e * (var_e + (mean_e - mean) ** 2)) / safe,
                0.0,
            )
            for k in QUANTILE_KEYS:
                s[k] = s[k] + w_e * q_e[k]
            s["w"], s["mean"], s["var"] = w, mean, var
            s["min"] = np.fmin(s["min"], mn)
            s["max"] = np.fmax(s["max"], mx)
            s["count"] = s["count"] + int(cnt)

    def result(self) -> dict[str, dict[str, np.ndarray]]:
        out: dict[str, dict[str, np.ndarray]] = {}
        for name, s in self._state.items():
            spec = self.specs[name]
            has = s["w"] > 0
            safe = np.maximum(s["w"], 1e-300)
            d = {
                "min": _kind_cast(s["min"], spec) if has.all() else s["min"].copy(),
                "max": _kind_cast(s["max"], spec) if has.all() else s["max"].copy(),
                "mean": np.where(has, s["mean"], np.nan),
                "std": np.where(has, np.sqrt(np.maximum(s["var"], 0.0)), np.nan),
                "count": s["count"].copy(),
            }
            for k in QUANTILE_KEYS:
                d[k] = np.where(has, s[k] / safe, np.nan)
            out[name] = d
        return out


def stats_to_json(stats: Mapping[str, Mapping[str, np.ndarray]]) -> dict:
    """Nested lists for ``meta/stats.json`` (NaN stays NaN, which Python's json and LeRobot accept)."""
    return {name: {k: np.asarray(v).tolist() for k, v in st.items()} for name, st in stats.items()}


def stats_from_json(d: Mapping) -> dict[str, dict[str, np.ndarray]]:
    return {name: {k: np.asarray(v) for k, v in st.items()} for name, st in d.items()}
