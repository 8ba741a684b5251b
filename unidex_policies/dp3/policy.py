"""DP3 as a UniDex policy (:class:`unidex_core.policy.contract.PolicyFamily`).

:class:`DP3Policy` consumes the batches of :func:`unidex_core.policy.batch.prepare_batch` (normalised state, the
normalised relative FAAS chunk, its mask, the point clouds). With ``action_space="native"`` it converts the chunk
and the state to the dataset hand's own vector (:mod:`.native`), trains and samples there, and converts the sample
back to FAAS in :meth:`DP3Policy.predict_chunk`, so ``unidex eval`` and the deployment API treat it like any
other policy. Slots outside the modelled sides (and unused slots) are filled with "hold": the relative identity
wrist and the current joint values.
"""

from __future__ import annotations

from typing import Any

import torch

from unidex_core import faas
from unidex_core.errors import InputError
from unidex_core.faas import Normalizer
from unidex_core.policy.batch import TorchNormalizer

from unidex_policies.dp3.config import DP3Config
from unidex_policies.dp3.model import DP3Net
from unidex_policies.dp3.native import NativeActions, native_layout

__all__ = ["DP3Policy", "DP3Family", "FAMILY", "hand_from_metadata"]

_IDENTITY9 = faas.pose9d_from_matrix(__import__("numpy").eye(4))


def hand_from_metadata(cfg: DP3Config, metas: list[dict]) -> DP3Config:
    """Fill ``hand``/``sides``/``native_dim`` of a native-action config from datasets' ``meta/unidex.json``."""
    if cfg.action_space != "native":
        return cfg
    from unidex_core.registry import get_registry

    hands = sorted({h for m in metas for h in (m.get("hands") or [])})
    if cfg.hand is None:
        if len(hands) != 1:
            raise InputError(f"dp3 with action_space=native models one hand's joints, and the datasets hold "
                             f"{hands or 'no recorded hand'}: pass --set hand=NAME or --set action_space=faas")
        cfg.hand = hands[0]
    elif hands and hands != [cfg.hand]:
        raise InputError(f"dp3: hand={cfg.hand!r} but the datasets hold {hands}")
    spec = get_registry().hands.get(cfg.hand)
    if cfg.sides is None:
        meta_sides = {s for m in metas for s in (m.get("sides") or [])}
        cfg.sides = tuple(s for s in faas.SIDE_ORDER if s in spec.sides and (not meta_sides or s in meta_sides))
    cfg.native_dim = sum(9 + _free_joints(spec, s) for s in cfg.sides)
    return cfg


def _free_joints(spec, side: str) -> int:
    fm = faas.faas_map(spec, side)
    return len(fm.joint_names) - len(fm.mimic)


class DP3Policy(torch.nn.Module):
    """The trainable policy: ``loss(batch)``, ``predict_chunk(batch)``; ``forward`` is the loss (for DDP)."""

    def __init__(self, config: DP3Config, normalizer: Normalizer):
        super().__init__()
        self.config = config
        self.normalizer = TorchNormalizer(normalizer)
        self.native = None
        if config.action_space == "native":
            if config.hand is None:
                raise InputError("dp3 with action_space=native needs the dataset's hand: `unidex train` and "
                                 "lerobot-train fill it from the dataset; elsewhere pass hand=NAME "
                                 "(or action_space='faas')")
            from unidex_core.registry import get_registry

            spec = get_registry().hands.get(config.hand)
            sides = config.sides or tuple(s for s in faas.SIDE_ORDER if s in spec.sides)
            self.native = NativeActions(native_layout(spec, sides, normalizer))
            if config.native_dim not in (None, self.native.dim):
                raise ValueError(f"dp3: native_dim {config.native_dim} != {self.native.dim} of {config.hand} {sides}")
            config.sides, config.native_dim = tuple(self.native.layout.sides), self.native.dim
        dim = self.native.dim if self.native is not None else faas.DIM
        self.net = DP3Net(config, action_dim=dim, state_dim=dim)
        self.register_buffer("identity9", torch.as_tensor(_IDENTITY9, dtype=torch.float32), persistent=False)

    # --- observation -> condition
    def _condition(self, batch: dict[str, Any], generator: torch.Generator | None) -> torch.Tensor:
        if "points" not in batch:
            raise ValueError("dp3 needs point clouds (observation.pointcloud): convert the dataset with --points N")
        state, smask = batch["state"], batch.get("state_mask")
        smask = torch.ones_like(state, dtype=torch.bool) if smask is None else smask.to(state.device)
        if self.native is not None:
            state, smask = self.native.to_native(state), self.native.mask_to_native(smask)
        return self.net.condition(batch["points"].to(state.device), state * smask.to(state.dtype), generator)

    def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        actions, mask = batch["actions"], batch.get("action_mask")
        if self.native is not None:
            actions = self.native.to_native(actions)
            mask = None if mask is None else self.native.mask_to_native(mask)
        return self.net.loss(self._condition(batch, generator), actions, mask, generator)

    def forward(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        return self.loss(batch, generator)

    def hold_chunk(self, batch: dict[str, Any], horizon: int) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk that holds the current pose (identity wrists, current joints)."""
        raw = batch["state_raw"].clone()
        for side in faas.SIDE_ORDER:
            raw[:, faas.WRIST[side]] = self.identity9
        return self.normalizer.normalize(raw)[:, None].expand(-1, horizon, -1)

    def to_faas(self, native: torch.Tensor, batch: dict[str, Any]) -> torch.Tensor:
        """Native chunk ``(B, H, D)`` -> normalised relative FAAS ``(B, H, 82)`` (other slots: hold)."""
        return self.native.to_faas(native, self.hold_chunk(batch, native.shape[1]))

    @torch.no_grad()
    def predict_chunk(self, batch: dict[str, Any], generator: torch.Generator | None = None,
                      **options: Any) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk; ``options``: ``num_steps`` (DDIM steps)."""
        unknown = set(options) - {"num_steps"}
        if unknown:
            raise TypeError(f"dp3 predict_chunk: unknown options {sorted(unknown)} (valid: num_steps)")
        cond = self._condition(batch, generator)
        x = self.net.sample(cond, self.config.chunk_size, generator, options.get("num_steps"))
        return self.to_faas(x, batch) if self.native is not None else x


class DP3Family:
    name = "dp3"
    lerobot_type = "unidex_dp3"
    config_class = DP3Config

    def make_config(self, preset: str = "tiny", **overrides: Any) -> DP3Config:
        return DP3Config(preset=preset, **overrides)

    def config_from_dict(self, d: dict[str, Any]) -> DP3Config:
        return DP3Config.from_dict(d)

    def configure_for_data(self, config: DP3Config, metas: list[dict]) -> DP3Config:
        """``unidex train``: the datasets' metadata (``meta/unidex.json``) names the hand of the native space."""
        return hand_from_metadata(config, metas)

    def build(self, config: DP3Config, normalizer: Normalizer) -> DP3Policy:
        return DP3Policy(config, normalizer)


FAMILY = DP3Family()
