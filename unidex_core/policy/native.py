"""The hand's own low-dimensional action vector <-> the normalised FAAS vector (SPEC §9: DP and DP3 output native
joints).

One owner for every policy that models a hand's native action space (``unidex_policies.dp``, ``unidex_policies.dp3``).

Native layout, per side in ``sides`` (right before left): the side's 9-D wrist (the FAAS wrist dims as they are:
in a chunk the wrist relative to the current one, in a state ``T_camera_wrist``), then the side's *independent*
joints in URDF order (a mimic joint is not a degree of freedom: it is derived from its master when the vector
goes back to FAAS, exactly as ``FaasMap.decode_joints(enforce_mimic=True)`` does). Each joint is normalised to
[-1, 1] by its own URDF limits, ``q_n = 2 (q - mid) / (hi - lo)`` (0 for a zero-range joint).

Everything is affine: FAAS slot ``s`` of joint ``j`` holds ``scale_j q_j + offset_j``, the FAAS normaliser maps a
slot to ``2 (x - mid_s) / span_s``, and a mimic joint is ``mult q_master + off``. :func:`native_layout` composes
these in float64 into per-dimension gathers and affine coefficients; :class:`NativeActions` applies them in torch.

A policy config that uses this module has the fields ``action_space`` (``native`` or ``faas``), ``hand``,
``sides`` and ``native_dim``; :func:`hand_from_metadata` fills the last three from the datasets'
``meta/unidex.json``, :func:`build_native` makes the torch module (``None`` for ``faas``), and
:func:`model_state` / :func:`model_targets` / :func:`model_chunk_to_faas` convert a prepared batch
(:func:`unidex_core.policy.batch.prepare_batch`) to and from the modelled space, and :class:`NativePolicy` is the base
of the policy modules.

The layout and :func:`hand_from_metadata` are numpy-only; the torch parts exist when torch is installed.
"""

from __future__ import annotations

import importlib.util
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core import faas
from unidex_core.errors import InputError
from unidex_core.policy.config import ConfigT, RecipeFamily

__all__ = ["NativeLayout", "native_layout", "free_joints", "hand_from_metadata", "lerobot_dataset_unidex_meta",
           "NativeActions", "build_native", "model_state", "model_targets", "hold_chunk", "model_chunk_to_faas",
           "NativePolicy", "NativeFamily"]


@dataclass(frozen=True)
class NativeLayout:
    """``native[i] = enc_a[i] * faas_n[src[i]] + enc_b[i]``;
    ``faas_n[dst[m]] = dec_c[m] * native[dec_src[m]] + dec_d[m]``."""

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


def free_joints(spec, side: str) -> int:
    """Independent (non-mimic) joints of ``spec``'s ``side``: its native joint width."""
    fm = faas.faas_map(spec, side)
    return len(fm.joint_names) - len(fm.mimic)


def native_layout(spec, sides, normalizer: faas.Normalizer) -> NativeLayout:
    """The layout of ``spec``'s ``sides`` under the FAAS normaliser ``normalizer`` (float64 coefficients)."""
    sides = tuple(s for s in faas.SIDE_ORDER if s in tuple(sides))
    if not sides:
        raise ValueError(f"{spec.name}: no side to model (sides {sides})")
    low, high = np.asarray(normalizer.low, float), np.asarray(normalizer.high, float)
    span, mid = high - low, (high + low) / 2
    ok = span > normalizer.eps
    hs = np.where(ok, span / 2, 1.0)
    names: list[str] = []
    src: list[int] = []
    ea: list[float] = []
    eb: list[float] = []
    dst: list[int] = []
    dsrc: list[int] = []
    dc: list[float] = []
    dd: list[float] = []
    for side in sides:
        if side not in spec.sides:
            raise ValueError(f"{spec.name} has no {side} side (sides: {', '.join(spec.sides)})")
        base = len(src)
        for k, i in enumerate(range(faas.WRIST[side].start, faas.WRIST[side].stop)):
            names.append(f"{side}.wrist[{k}]")
            src.append(i)
            ea.append(1.0)
            eb.append(0.0)
            dst.append(i)
            dsrc.append(base + k)
            dc.append(1.0)
            dd.append(0.0)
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
                ea.append(0.0)
                eb.append(0.0)
        for j in range(len(fm.joint_names)):
            r, a, b = mimic.get(j, (j, 1.0, 0.0))  # q_j = a q_r + b; masters are never mimic joints (MimicMap)
            lo, hi = limits[fm.joint_names[r]]
            qmid, qhs = (lo + hi) / 2, (hi - lo) / 2
            s = j0 + int(fm.slots[j])
            # q_r = q_n qhs + qmid ; q_j = a q_r + b ; x = scale q_j + offset ; faas_n = (x - mid_s) / hs_s
            dst.append(s)
            dsrc.append(col[r])
            if ok[s]:
                dc.append(fm.scale[j] * a * qhs / hs[s])
                dd.append((fm.scale[j] * (a * qmid + b) + fm.offset[j] - mid[s]) / hs[s])
            else:
                dc.append(0.0)
                dd.append(0.0)
    arr = lambda x, t=float: np.asarray(x, dtype=t)  # noqa: E731
    return NativeLayout(spec.name, sides, tuple(names), arr(src, np.int64), arr(ea), arr(eb), arr(dst, np.int64),
                        arr(dsrc, np.int64), arr(dc), arr(dd))


def hand_from_metadata(cfg, metas: list[dict], policy: str):
    """Fill ``hand``/``sides``/``native_dim`` of a native-action config from datasets' ``meta/unidex.json``.

    ``policy`` names the policy in the errors. A ``faas`` config is returned unchanged.
    """
    if cfg.action_space != "native":
        return cfg
    from unidex_core.registry import get_registry

    hands = sorted({h for m in metas for h in (m.get("hands") or [])})
    if cfg.hand is None:
        if len(hands) != 1:
            raise InputError(f"{policy} with action_space=native models one hand's joints, and the datasets hold "
                             f"{hands or 'no recorded hand'}: pass --set hand=NAME or --set action_space=faas")
        cfg.hand = hands[0]
    elif hands and hands != [cfg.hand]:
        raise InputError(f"{policy}: hand={cfg.hand!r} but the datasets hold {hands}")
    spec = get_registry().hands.get(cfg.hand)
    if cfg.sides is None:
        meta_sides = {s for m in metas for s in (m.get("sides") or [])}
        cfg.sides = tuple(s for s in faas.SIDE_ORDER if s in spec.sides and (not meta_sides or s in meta_sides))
    cfg.native_dim = sum(9 + free_joints(spec, s) for s in cfg.sides)
    return cfg


def lerobot_dataset_unidex_meta(dataset_meta) -> dict:
    """``meta/unidex.json`` of the dataset behind LeRobot's ``LeRobotDatasetMetadata`` (``{}`` when it has none)."""
    from unidex_core.exchange.layout import UNIDEX_PATH

    root = getattr(dataset_meta, "root", None)
    path = Path(root) / UNIDEX_PATH if root is not None else None
    return json.loads(path.read_text()) if path is not None and path.is_file() else {}


# the layout itself is numpy; its torch modules exist where torch is installed
if importlib.util.find_spec("torch") is not None:
    import torch

    from unidex_core.policy.batch import TorchNormalizer

    class NativeActions(torch.nn.Module):
        """:class:`NativeLayout` in torch (non-persistent buffers: derived from the config and the hand)."""

        src: torch.Tensor
        dst: torch.Tensor
        dec_src: torch.Tensor
        enc_a: torch.Tensor
        enc_b: torch.Tensor
        dec_c: torch.Tensor
        dec_d: torch.Tensor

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

    _IDENTITY9 = faas.pose9d_from_matrix(np.eye(4))

    def build_native(cfg, normalizer: faas.Normalizer, policy: str) -> NativeActions | None:
        """The native map of a config (``None`` for ``action_space=faas``); sets ``cfg.sides``/``cfg.native_dim``."""
        if cfg.action_space != "native":
            return None
        if cfg.hand is None:
            raise InputError(f"{policy} with action_space=native needs the dataset's hand: `unidex train` and "
                             "lerobot-train fill it from the dataset; elsewhere pass hand=NAME "
                             "(or action_space='faas')")
        from unidex_core.registry import get_registry

        spec = get_registry().hands.get(cfg.hand)
        sides = cfg.sides or tuple(s for s in faas.SIDE_ORDER if s in spec.sides)
        native = NativeActions(native_layout(spec, sides, normalizer))
        if cfg.native_dim not in (None, native.dim):
            raise ValueError(f"{policy}: native_dim {cfg.native_dim} != {native.dim} of {cfg.hand} {sides}")
        cfg.sides, cfg.native_dim = tuple(native.layout.sides), native.dim
        return native

    def model_state(batch: dict[str, Any], native: NativeActions | None) -> torch.Tensor:
        """``(B, D)`` the prepared batch's normalised state in the modelled space, absent slots zeroed.

        ``D`` is the native width, or 82 (``native=None``).
        """
        state, smask = batch["state"], batch.get("state_mask")
        smask = torch.ones_like(state, dtype=torch.bool) if smask is None else smask.to(state.device)
        if native is not None:
            state, smask = native.to_native(state), native.mask_to_native(smask)
        return state * smask.to(state.dtype)

    def model_targets(batch: dict[str, Any], native: NativeActions | None
                      ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(B, H, D)`` target chunk and its ``(B, H, D)`` bool loss mask (``None``: unmasked) in the modelled
        space."""
        actions, mask = batch["actions"], batch.get("action_mask")
        if native is not None:
            actions = native.to_native(actions)
            mask = None if mask is None else native.mask_to_native(mask)
        return actions, mask

    def hold_chunk(batch: dict[str, Any], normalizer, horizon: int) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk that holds the current pose (identity wrists, current joints).

        ``normalizer``: the policy's :class:`~unidex_core.policy.batch.TorchNormalizer`.
        """
        raw = batch["state_raw"].clone()
        ident = torch.as_tensor(_IDENTITY9, dtype=raw.dtype, device=raw.device)
        for side in faas.SIDE_ORDER:
            raw[:, faas.WRIST[side]] = ident
        return normalizer.normalize(raw)[:, None].expand(-1, horizon, -1)

    def model_chunk_to_faas(x: torch.Tensor, batch: dict[str, Any], native: NativeActions | None,
                            normalizer) -> torch.Tensor:
        """A sampled ``(B, H, D)`` chunk -> normalised relative FAAS ``(B, H, 82)``.

        Native: the slots of sides (and joints) it does not model hold the current pose (:func:`hold_chunk`).
        """
        if native is None:
            return x
        return native.to_faas(x, hold_chunk(batch, normalizer, x.shape[1]))

    class NativePolicy(torch.nn.Module):
        """What a native-action policy module (DP, DP3) holds before its network: ``config``, the FAAS
        ``normalizer`` (:class:`~unidex_core.policy.batch.TorchNormalizer`), the native map ``native``
        (:func:`build_native`, errors naming ``config.policy_name``; ``None`` for ``action_space=faas``) and
        ``model_dim``, the width of the modelled action and state vectors (the native width, or 82). The subclass
        builds its network and gives ``loss`` and ``predict_chunk``; ``forward`` is the loss (for DDP)."""

        def __init__(self, config, normalizer: faas.Normalizer):
            super().__init__()
            self.config = config
            self.normalizer = TorchNormalizer(normalizer)
            self.native = build_native(config, normalizer, config.policy_name)
            self.model_dim = self.native.dim if self.native is not None else faas.DIM

        def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
            raise NotImplementedError

        def forward(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
            return self.loss(batch, generator)


class NativeFamily(RecipeFamily[ConfigT]):
    """The family of a native-action policy (DP, DP3): ``configure_for_data`` fills the hand of the native space
    from the datasets' metadata (:func:`hand_from_metadata`, errors naming ``name``) and ``build`` is
    ``policy_class(config, normalizer)``; the subclass sets ``name``, ``lerobot_type``, ``config_class`` and
    ``policy_class``."""

    name: str
    policy_class: Any

    def configure_for_data(self, config: ConfigT, metas: list[dict]) -> ConfigT:
        """``unidex train``: the datasets' metadata (``meta/unidex.json``) names the hand of the native space."""
        return hand_from_metadata(config, metas, self.name)

    def build(self, config: ConfigT, normalizer: faas.Normalizer) -> Any:
        return self.policy_class(config, normalizer)
