"""The hand's own low-dimensional action vector <-> the normalised FAAS vector (SPEC §9: DP and DP3 output native joints).

Native layout, per side in ``sides`` (right before left): the side's 9-D wrist (the FAAS wrist dims as they are:
in a chunk the wrist relative to the current one, in a state ``T_camera_wrist``), then the side's *independent*
joints in URDF order (a mimic joint is not a degree of freedom: it is derived from its master when the vector
goes back to FAAS, exactly as ``FaasMap.decode_joints(enforce_mimic=True)`` does). Each joint is normalised to
[-1, 1] by its own URDF limits, ``q_n = 2 (q - mid) / (hi - lo)`` (0 for a zero-range joint).

Everything is affine: FAAS slot ``s`` of joint ``j`` holds ``scale_j q_j + offset_j``, the FAAS normaliser maps a
slot to ``2 (x - mid_s) / span_s``, and a mimic joint is ``mult q_master + off``. :func:`native_layout` composes
these in float64 into per-dimension gathers and affine coefficients; :class:`NativeActions` applies them in torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unidex_core import faas

__all__ = ["NativeLayout", "native_layout", "NativeActions"]


@dataclass(frozen=True)
class NativeLayout:
    """``native[i] = enc_a[i] * faas_n[src[i]] + enc_b[i]``; ``faas_n[dst[m]] = dec_c[m] * native[dec_src[m]] + dec_d[m]``."""

    hand: str
    sides: tuple[str, ...]
    names: tuple[str, ...]
    src: np.ndarray
    enc_a: np.ndarray
    enc_b: np.ndarray
    dst: np.ndarray
    dec_src: np.ndarray
    dec_c: np.ndarray
    dec_d: np.ndarray

    @property
    def dim(self) -> int:
        return len(self.src)


def _root(j: int, mimic: dict[int, tuple[int, float, float]]) -> tuple[int, float, float]:
    """``(root, a, b)`` with ``q_j = a q_root + b`` through (possibly chained) mimic relations."""
    a, b, seen = 1.0, 0.0, set()
    while j in mimic:
        if j in seen:
            raise ValueError("mimic joints form a cycle")
        seen.add(j)
        m, mult, off = mimic[j]
        a, b = a * mult, a * off + b  # q_target = a (mult q_m + off) + b
        j = m
    return j, a, b


def native_layout(spec, sides, normalizer: faas.Normalizer) -> NativeLayout:
    """The layout of ``spec``'s ``sides`` under the FAAS normaliser ``normalizer`` (float64 coefficients)."""
    sides = tuple(s for s in faas.SIDE_ORDER if s in tuple(sides))
    if not sides:
        raise ValueError(f"{spec.name}: no side to model (sides {sides})")
    low, high = np.asarray(normalizer.low, float), np.asarray(normalizer.high, float)
    span, mid = high - low, (high + low) / 2
    ok = span > normalizer.eps
    hs = np.where(ok, span / 2, 1.0)
    names, src, ea, eb = [], [], [], []
    dst, dsrc, dc, dd = [], [], [], []
    for side in sides:
        if side not in spec.sides:
            raise ValueError(f"{spec.name} has no {side} side (sides: {', '.join(spec.sides)})")
        base = len(src)
        for k, i in enumerate(range(faas.WRIST[side].start, faas.WRIST[side].stop)):
            names.append(f"{side}.wrist[{k}]")
            src.append(i), ea.append(1.0), eb.append(0.0)
            dst.append(i), dsrc.append(base + k), dc.append(1.0), dd.append(0.0)
        fm = faas.faas_map(spec, side)
        limits = spec.urdf_info(side).limits()
        mimic = {j: (m, mult, off) for j, m, mult, off in fm.mimic}
        free = [j for j in range(len(fm.joint_names)) if j not in mimic]
        col = {}
        j0 = faas.JOINTS[side].start
        for j in free:
            lo, hi = limits[fm.joint_names[j]]
            qmid, qhs = (lo + hi) / 2, (hi - lo) / 2
            s = j0 + int(fm.slots[j])
            col[j] = len(src)
            names.append(f"{side}.{fm.joint_names[j]}")
            src.append(s)
            if qhs * 2 > normalizer.eps and ok[s]:
                # q = (faas_n hs_s + mid_s - offset) / scale ; q_n = (q - qmid) / qhs
                ea.append(hs[s] / (fm.scale[j] * qhs))
                eb.append(((mid[s] - fm.offset[j]) / fm.scale[j] - qmid) / qhs)
            else:
                ea.append(0.0), eb.append(0.0)
        for j in range(len(fm.joint_names)):
            r, a, b = _root(j, mimic)
            lo, hi = limits[fm.joint_names[r]]
            qmid, qhs = (lo + hi) / 2, (hi - lo) / 2
            s = j0 + int(fm.slots[j])
            # q_r = q_n qhs + qmid ; q_j = a q_r + b ; x = scale q_j + offset ; faas_n = (x - mid_s) / hs_s
            dst.append(s), dsrc.append(col[r])
            if ok[s]:
                dc.append(fm.scale[j] * a * qhs / hs[s])
                dd.append((fm.scale[j] * (a * qmid + b) + fm.offset[j] - mid[s]) / hs[s])
            else:
                dc.append(0.0), dd.append(0.0)
    arr = lambda x, t=float: np.asarray(x, dtype=t)  # noqa: E731
    return NativeLayout(spec.name, sides, tuple(names), arr(src, np.int64), arr(ea), arr(eb), arr(dst, np.int64),
                        arr(dsrc, np.int64), arr(dc), arr(dd))


try:
    import torch
except ImportError:  # pragma: no cover - the layout itself is numpy
    torch = None


if torch is not None:

    class NativeActions(torch.nn.Module):
        """:class:`NativeLayout` in torch (non-persistent buffers: derived from the config and the hand)."""

        def __init__(self, layout: NativeLayout):
            super().__init__()
            self.layout = layout
            for k in ("src", "dst", "dec_src"):
                self.register_buffer(k, torch.as_tensor(getattr(layout, k)), persistent=False)
            for k in ("enc_a", "enc_b", "dec_c", "dec_d"):
                self.register_buffer(k, torch.as_tensor(getattr(layout, k), dtype=torch.float32), persistent=False)

        @property
        def dim(self) -> int:
            return self.layout.dim

        def to_native(self, x: torch.Tensor) -> torch.Tensor:
            """``(..., 82)`` normalised FAAS -> ``(..., D)`` normalised native."""
            return x[..., self.src] * self.enc_a + self.enc_b

        def mask_to_native(self, mask: torch.Tensor) -> torch.Tensor:
            """``(..., 82)`` bool slot mask -> ``(..., D)``: a native dim counts where its FAAS slot does."""
            return mask[..., self.src]

        def to_faas(self, native: torch.Tensor, base: torch.Tensor) -> torch.Tensor:
            """``(..., D)`` native -> ``(..., 82)``: ``base`` with the modelled sides' wrist and joint slots written."""
            out = base.clone()
            out[..., self.dst] = native[..., self.dec_src] * self.dec_c + self.dec_d
            return out
else:  # pragma: no cover
    NativeActions = None
