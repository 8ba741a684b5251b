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
- Masked features (:data:`MASKS`: ``observation.state`` and ``action``, masked by
  ``observation.faas_mask``, same shape): an absent hand is stored as an identity wrist and zero
  joints, and a dim the robot does not drive as 0, so their statistics are computed over the
  entries whose mask is True only (per dim). In the aggregate an episode weighs, per dim, by its
  number of present entries (the mask's ``mean * count``, so a resumed writer gets the same numbers
  from the episodes table). ``count`` stays the number of frames. A dim with no present entry
  gets neutral statistics: mean 0, std 1, min -1, max 1, quantiles ``2q - 1`` (those of a uniform
  on [-1, 1]); and in ``meta/stats.json`` a present dim whose std is 0 (up to float rounding,
  ``std <= 1e-7 * max(1, |mean|)``: a constant dim) gets std 1, so LeRobot's mean/std
  normalisation never divides by zero. Per-episode rows keep the true std (the aggregate needs
  it).
"""

from __future__ import annotations

import hashlib
import threading
import warnings
import weakref
from collections import deque
from collections.abc import Mapping

import numpy as np

from unidex_core.exchange.features import ACTION, FAAS_MASK, STATE, FeatureSpec

__all__ = ["QUANTILES", "QUANTILE_KEYS", "STAT_KEYS", "QUANTILE_SAMPLES", "MASKS", "NEUTRAL",
           "RunningStats", "StatsAggregate", "update_episode_stats", "stats_to_json", "stats_from_json"]

QUANTILES: tuple[float, ...] = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS: tuple[str, ...] = tuple(f"q{int(round(q * 100)):02d}" for q in QUANTILES)
STAT_KEYS: tuple[str, ...] = ("min", "max", "mean", "std", "count") + QUANTILE_KEYS
QUANTILE_SAMPLES = 1 << 16

MASKS: dict[str, str] = {STATE: FAAS_MASK, ACTION: FAAS_MASK}
"""Feature -> the bool feature of the same shape that says which of its entries are present."""

NEUTRAL: dict[str, float] = {"mean": 0.0, "std": 1.0, "min": -1.0, "max": 1.0,
                             **{k: 2.0 * q - 1.0 for k, q in zip(QUANTILE_KEYS, QUANTILES, strict=True)}}
"""The statistics of a masked dim that is never present (a uniform on [-1, 1]; std 1, not its 0.58)."""

#: a present dim of a masked feature with ``std <= CONSTANT_STD_RTOL * max(1, |mean|)`` is constant
CONSTANT_STD_RTOL = 1e-7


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


class _Episode:
    """The :class:`RunningStats` built together for one episode (weak references)."""

    __slots__ = ("seed_text", "members", "__weakref__")

    def __init__(self, seed_text: str):
        self.seed_text = seed_text
        self.members: weakref.WeakValueDictionary[str, RunningStats] = weakref.WeakValueDictionary()


_local = threading.local()


def _join_episode(rs: RunningStats, seed_text: str) -> _Episode:
    """The episode group ``rs`` belongs to: the one being built on this thread for ``seed_text``,
    or a new one when there is none or it already has a feature of ``rs``'s name."""
    ep = getattr(_local, "episode", None)
    if ep is None or ep.seed_text != seed_text or rs.spec.name in ep.members:
        ep = _local.episode = _Episode(seed_text)
    ep.members[rs.spec.name] = rs
    return ep


class RunningStats:
    """Streaming statistics of one feature over one episode.

    Args:
        spec: the feature.
        seed_text: seeds the quantile subsample (use the episode key: reruns give equal stats).

    Masked features (:data:`MASKS`) count only their present entries. The mask comes either with
    the batch (``update(batch, valid=mask)``, or :func:`update_episode_stats` for all features at
    once) or, when ``update`` is called without it, from the mask feature's own
    :class:`RunningStats` of the same episode: the ones built one after another on one thread
    with the same ``seed_text`` (as ``{name: RunningStats(spec, key) for ...}`` does) form the
    episode, and the i-th batch of a masked feature is paired with the i-th batch of its mask
    (whichever comes first waits for the other). Without a mask in the episode, all entries count.
    """

    def __init__(self, spec: FeatureSpec, seed_text: str = "", quantile_samples: int = QUANTILE_SAMPLES):
        self.spec = spec
        self.channels = spec.shape[-1]
        self.frames = 0
        c = self.channels
        self._n: np.ndarray = np.zeros(c)
        self._mean: np.ndarray = np.zeros(c)
        self._m2: np.ndarray = np.zeros(c)
        self._min: np.ndarray = np.full(c, np.nan)
        self._max: np.ndarray = np.full(c, np.nan)
        self._k = int(quantile_samples)
        self._rng = np.random.default_rng(_seed(f"{spec.name}|{seed_text}"))
        self._res_rows: np.ndarray = np.empty((0, c))  # (<= k, c)
        self._res_pri: np.ndarray = np.empty(0)  # (<= k,)
        self.mask_name: str | None = MASKS.get(spec.name)
        self.masked = False
        """Whether a mask was applied (then never-present channels get :data:`NEUTRAL` values)."""
        self._explicit = False
        self._pending: deque[np.ndarray] = deque()  # batches waiting for their mask
        self._waiting: deque[np.ndarray] = deque()  # masks waiting for their batch
        self._episode = _join_episode(self, seed_text)

    # -- pairing with the mask feature's batches -----------------------------------------------
    def _mask_stats(self) -> RunningStats | None:
        if self.mask_name is None or self._explicit:
            return None
        m = self._episode.members.get(self.mask_name)
        if m is None or m.spec.shape != self.spec.shape or m.spec.np_dtype.kind != "b":
            return None
        return m

    def _give_mask(self, mask: np.ndarray) -> None:
        """This episode's mask feature got ``mask``: apply it to the oldest waiting batch."""
        if self._explicit:
            return
        if self._pending:
            self._add_paired(self._pending.popleft(), mask)
        else:
            self._waiting.append(np.array(mask, dtype=bool, copy=True))

    def _add_paired(self, batch: np.ndarray, mask: np.ndarray) -> None:
        mask = np.asarray(mask, dtype=bool)
        self._add(batch, mask if mask.shape == batch.shape else None)  # not this batch's mask: count all

    def _drain(self) -> None:
        while self._pending:  # the mask feature got fewer batches than this one: count them all
            self._add(self._pending.popleft(), None)

    def update(self, batch: np.ndarray, valid: np.ndarray | None = None) -> None:
        """Add frames: ``batch`` (T, *spec.shape); ``valid`` (same shape, bool): the present entries."""
        batch = np.asarray(batch)
        if valid is not None:
            self._explicit = True
            self._waiting.clear()
            self._drain()
            self._add(batch, np.asarray(valid, dtype=bool))
        elif self._mask_stats() is not None:
            if self._waiting:
                self._add_paired(batch, self._waiting.popleft())
            else:
                self._pending.append(np.array(batch, copy=True))
        else:
            self._add(batch, None)
        for rs in list(self._episode.members.values()):
            if rs is not self and rs.mask_name == self.spec.name and rs._mask_stats() is self:
                rs._give_mask(batch)

    def _add(self, batch: np.ndarray, valid: np.ndarray | None) -> None:
        t = int(batch.shape[0])
        if t == 0:
            return
        if valid is not None:
            if valid.shape != batch.shape:
                raise ValueError(f"stats of '{self.spec.name}': mask shape {valid.shape} "
                                 f"!= batch shape {batch.shape}")
            self.masked = True
            batch = np.where(valid, batch.astype(np.float64), np.nan)
        self.frames += t
        x: np.ndarray = np.asarray(batch).reshape(-1, self.channels)
        compiled = _compiled_moments(x)
        finite = np.isfinite(x) if compiled is None and x.dtype.kind == "f" else None
        if compiled is not None:  # one compiled pass over a finite float batch
            s1, s2, bmin, bmax = compiled
            nb = np.full(self.channels, float(x.shape[0]))
            mb = s1 / nb
            m2b = np.maximum(s2 - s1 * mb, 0.0)
        elif finite is None or bool(finite.all()):  # one pass per moment, float64 accumulators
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
        pri: np.ndarray = self._rng.random(x.shape[0])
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
        """The episode's statistics: arrays of shape (C,), ``count`` (1,) (the number of frames).

        A channel without a finite value gets NaN, or :data:`NEUTRAL` values when a mask was applied.
        """
        self._drain()
        with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            has = self._n > 0
            mean = np.where(has, self._mean, np.nan)
            std = np.where(has, np.sqrt(np.maximum(self._m2 / np.maximum(self._n, 1), 0.0)), np.nan)
            qs = nan_quantiles(self._res_rows, QUANTILES, self.channels)
        out = {"min": self._min.copy(), "max": self._max.copy(), "mean": mean, "std": std}
        for key, q in zip(QUANTILE_KEYS, qs, strict=True):
            out[key] = np.asarray(q, dtype=np.float64)
        if self.masked:
            out = _with_neutral(out, has)
            has = np.ones_like(has)
        out["min"] = _kind_cast(out["min"], self.spec) if has.all() else out["min"]
        out["max"] = _kind_cast(out["max"], self.spec) if has.all() else out["max"]
        out["count"] = np.array([self.frames], dtype=np.int64)
        return out


def _compiled_moments(x: np.ndarray):
    """``(sum, sum of squares, min, max)`` (float64, per column) of a finite float batch ``x (rows, C)`` by the
    compiled kernel, or ``None`` (numba missing or off, an integer batch, a non-finite value, a small batch)."""
    if x.dtype not in (np.float32, np.float64) or x.size < 4096:
        return None
    from unidex_core.pointcloud.fps import numba_available

    if not numba_available():
        return None
    from unidex_core.exchange._stats_kernels import moments

    ok, s1, s2, lo, hi = moments(np.ascontiguousarray(x))
    return (s1, s2, lo, hi) if ok else None


def _with_neutral(st: dict[str, np.ndarray], present: np.ndarray) -> dict[str, np.ndarray]:
    """``st`` with :data:`NEUTRAL` values in the channels that are not ``present``."""
    return {k: (np.where(present, np.asarray(v, dtype=np.float64), NEUTRAL[k]) if k in NEUTRAL else v)
            for k, v in st.items()}


def update_episode_stats(stats: Mapping[str, RunningStats], batches: Mapping[str, np.ndarray]) -> None:
    """Add one batch of every feature, each masked feature (:data:`MASKS`) with its mask's batch."""
    for name, batch in batches.items():
        mask = MASKS.get(name)
        if mask is not None and mask in batches and np.shape(batches[mask]) == np.shape(batch):
            stats[name].update(batch, valid=batches[mask])
        else:
            stats[name].update(batch)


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

    NaN channels of an episode get zero weight; a channel never finite stays NaN. A masked feature
    (:data:`MASKS`, when its mask is among the episode's stats) weighs each episode, per channel, by
    its present entries (the mask's ``mean * count``); its channels never present get
    :data:`NEUTRAL` statistics and a constant channel (std 0 up to float rounding) std 1.
    """

    def __init__(self, specs: Mapping[str, FeatureSpec]):
        self.specs = dict(specs)
        self._state: dict[str, dict[str, np.ndarray]] = {}
        self._masked: set[str] = set()

    @staticmethod
    def _present(ep: Mapping[str, Mapping[str, np.ndarray]], name: str, cnt: float,
                 shape: tuple[int, ...]) -> np.ndarray | None:
        """Per channel, the number of entries of ``name`` its mask marks present in this episode."""
        mask = ep.get(MASKS.get(name, ""), None)
        if mask is None:
            return None
        frac = np.asarray(mask["mean"], dtype=np.float64)
        if frac.shape != shape:
            return None
        return np.rint(np.clip(np.nan_to_num(frac), 0.0, 1.0) * cnt)

    def add(self, ep: Mapping[str, Mapping[str, np.ndarray]]) -> None:
        for name, st in ep.items():
            if name not in self.specs:
                continue
            cnt = float(np.asarray(st["count"]).reshape(-1)[0])
            mean_e = np.asarray(st["mean"], dtype=np.float64)
            present = self._present(ep, name, cnt, mean_e.shape)
            if present is not None:
                self._masked.add(name)
            w_e = np.where(np.isfinite(mean_e), cnt if present is None else present, 0.0)
            mean_e = np.where(w_e > 0, mean_e, 0.0)
            var_e = np.where(w_e > 0, np.asarray(st["std"], dtype=np.float64) ** 2, 0.0)
            mn = np.where(w_e > 0, np.asarray(st["min"], dtype=np.float64), np.nan)
            mx = np.where(w_e > 0, np.asarray(st["max"], dtype=np.float64), np.nan)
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
                "min": s["min"].copy(),
                "max": s["max"].copy(),
                "mean": np.where(has, s["mean"], np.nan),
                "std": np.where(has, np.sqrt(np.maximum(s["var"], 0.0)), np.nan),
            }
            for k in QUANTILE_KEYS:
                d[k] = np.where(has, s[k] / safe, np.nan)
            if name in self._masked:
                d = _with_neutral(d, has)
                constant = has & (d["std"] <= CONSTANT_STD_RTOL * np.maximum(1.0, np.abs(d["mean"])))
                d["std"] = np.where(constant, 1.0, d["std"])
                has = np.ones_like(has)
            d["min"] = _kind_cast(d["min"], spec) if has.all() else d["min"]
            d["max"] = _kind_cast(d["max"], spec) if has.all() else d["max"]
            d["count"] = s["count"].copy()
            out[name] = {k: d[k] for k in STAT_KEYS}
        return out


def stats_to_json(stats: Mapping[str, Mapping[str, np.ndarray]]) -> dict:
    """Nested lists for ``meta/stats.json`` (NaN stays NaN, which Python's json and LeRobot accept)."""
    return {name: {k: np.asarray(v).tolist() for k, v in st.items()} for name, st in stats.items()}


def stats_from_json(d: Mapping) -> dict[str, dict[str, np.ndarray]]:
    return {name: {k: np.asarray(v) for k, v in st.items()} for name, st in d.items()}
