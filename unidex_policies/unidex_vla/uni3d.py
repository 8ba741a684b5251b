"""Uni3D point-cloud encoder of UniDex-VLA (official_unidex.md §4.2), with the official checkpoint key layout.

``points (B, N, 6)`` [xyz metres, rgb 0..1] -> FPS ``pc_groups`` centres + kNN ``pc_group_size`` ->
per-point features ``[xyz - centre, rgb]`` (xyz only without ``pc_use_rgb``) -> PointNet patch encoder ->
``encoder2trans`` -> CLS token + positions (learned ``cls_pos``; ``pos_embed`` MLP of the centres) ->
``pc_depth`` EVA blocks (timm's ``EvaBlock``, no rope) -> ``(B, cfg.num_point_tokens, pc_width)``, no final norm.

Module names reproduce a Uni3D checkpoint's ``point_encoder.*`` keys once that prefix is stripped:
``encoder.first_conv.{0,1,3}``, ``encoder.second_conv.{0,1,3}``, ``encoder2trans``, ``cls_token``, ``cls_pos``,
``pos_embed.{0,2}``, ``visual.blocks.{i}`` (of the timm Eva model Uni3D keeps under ``visual``, only the
blocks are used). All dimensions come from :class:`UniDexVLAConfig`.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import nn

from .checkpoints import CheckpointError, LoadReport, read_state_dict, strict_load
from .config import UniDexVLAConfig
from .grouping import group

__all__ = ["Uni3DEncoder", "PatchEncoder", "load_uni3d_weights", "UNUSED_UNI3D_KEYS"]

# Keys (prefixes, after stripping ``point_encoder.``) of a Uni3D checkpoint that this encoder never uses.
UNUSED_UNI3D_KEYS: dict[str, str] = {
    "visual.patch_embed.": "timm Eva image patch embedding: Uni3D feeds point-patch tokens instead",
    "visual.pos_embed": "timm Eva image position embedding: Uni3D uses its own pos_embed MLP of the centres",
    "visual.cls_token": "timm Eva image CLS token: Uni3D uses its own cls_token",
    "visual.reg_token": "timm Eva register tokens: not used by Uni3D",
    "visual.rope.": "timm Eva rotary embedding: Uni3D calls the blocks without rope",
    "visual.norm_pre.": "timm Eva pre-transformer norm: not used by Uni3D",
    "visual.norm.": "timm Eva final norm: UniDex keeps all tokens without a final norm",
    "visual.fc_norm.": "timm Eva pooled-feature norm: UniDex keeps all tokens without a final norm",
    "visual.attn_pool.": "timm Eva attention pooling: not used by Uni3D",
    "visual.head.": "timm Eva classifier head: not used by Uni3D",
    "trans2embed.": "Uni3D projection to the CLIP embedding: UniDex uses the token features (trans2embed off)",
}
_PREFIX = "point_encoder."
_FOREIGN = "outside point_encoder.*: a part of the full Uni3D model (CLIP towers, logit scale) UniDex does not use"


class PatchEncoder(nn.Module):
    """PointNet patch encoder (Point-BERT / Uni3D ``Encoder``): one feature per group.

    With ``widths = (c1, c2, c3)`` (official ``(128, 256, 512)``): ``first_conv``: Conv1d(cin, c1), BN, ReLU,
    Conv1d(c1, c2); max over the group's points; the global feature is concatenated before the per-point
    ones (2 c2 channels); ``second_conv``: Conv1d(2 c2, c3), BN, ReLU, Conv1d(c3, out_dim); max over the points.
    """

    def __init__(self, in_channels: int, out_dim: int, widths: tuple[int, int, int] = (128, 256, 512)):
        super().__init__()
        c1, c2, c3 = (int(w) for w in widths)
        self.out_dim = out_dim
        self.first_conv = nn.Sequential(
            nn.Conv1d(in_channels, c1, 1), nn.BatchNorm1d(c1), nn.ReLU(inplace=True), nn.Conv1d(c1, c2, 1))
        self.second_conv = nn.Sequential(
            nn.Conv1d(2 * c2, c3, 1), nn.BatchNorm1d(c3), nn.ReLU(inplace=True), nn.Conv1d(c3, out_dim, 1))

    def forward(self, patches: torch.Tensor) -> torch.Tensor:
        """patches (B, G, K, cin) -> (B, G, out_dim)."""
        b, g, k, c = patches.shape
        x = patches.reshape(b * g, k, c).transpose(1, 2)  # (BG, cin, K)
        f = self.first_conv(x)  # (BG, c2, K)
        f_global = f.amax(dim=2, keepdim=True)  # (BG, c2, 1)
        f = torch.cat([f_global.expand(-1, -1, k), f], dim=1)  # (BG, 2 c2, K)
        f = self.second_conv(f)  # (BG, out_dim, K)
        return f.amax(dim=2).reshape(b, g, self.out_dim)


class _Visual(nn.Module):
    """Holds the EVA blocks under ``visual.blocks`` (the official checkpoint keeps the whole timm model there)."""

    def __init__(self, blocks: nn.ModuleList):
        super().__init__()
        self.blocks = blocks


def _eva_blocks(cfg: UniDexVLAConfig) -> nn.ModuleList:
    try:
        from timm.models.eva import EvaBlock
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("unidex-vla: the Uni3D encoder needs timm (pip install 'timm>=1.0,<1.1')") from err
    if cfg.pc_width % cfg.pc_heads:
        raise ValueError(f"unidex-vla: pc_width {cfg.pc_width} is not a multiple of pc_heads {cfg.pc_heads}")
    return nn.ModuleList([
        EvaBlock(
            dim=cfg.pc_width,
            num_heads=cfg.pc_heads,
            qkv_bias=True,
            qkv_fused=bool(cfg.pc_qkv_fused),
            mlp_ratio=cfg.pc_mlp_ratio,
            swiglu_mlp=bool(cfg.pc_swiglu),
            scale_mlp=bool(cfg.pc_scale_mlp),
            num_prefix_tokens=1,
        )  # norm_layer: timm's LayerNorm (eps 1e-6), as timm's Eva builds them; no layer scale, no drop path
        for _ in range(cfg.pc_depth)
    ])


class Uni3DEncoder(nn.Module):
    """Uni3D point encoder: ``forward(points (B, N, 6)) -> (B, cfg.num_point_tokens, cfg.pc_width)``."""

    def __init__(self, cfg: UniDexVLAConfig):
        super().__init__()
        self.cfg = cfg
        width = cfg.pc_width
        self.in_channels = 6 if cfg.pc_use_rgb else 3
        self.encoder = PatchEncoder(self.in_channels, cfg.pc_encoder_dim, cfg.pc_patch_widths)
        self.encoder2trans = nn.Linear(cfg.pc_encoder_dim, width)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, width))
        self.cls_pos = nn.Parameter(torch.zeros(1, 1, width))
        self.pos_embed = nn.Sequential(nn.Linear(3, 128), nn.GELU(), nn.Linear(128, width))
        self.visual = _Visual(_eva_blocks(cfg))
        self._init_weights()

    def _init_weights(self) -> None:
        if self.cls_token.is_meta:
            return
        nn.init.trunc_normal_(self.cls_token, std=0.02)
        nn.init.trunc_normal_(self.cls_pos, std=0.02)
        with torch.no_grad():
            for i, blk in enumerate(self.visual.blocks):  # timm Eva's init: trunc-normal linears, depth rescale
                for m in blk.modules():
                    if isinstance(m, nn.Linear):
                        nn.init.trunc_normal_(m.weight, std=0.02)
                        if m.bias is not None:
                            nn.init.zeros_(m.bias)
                scale = math.sqrt(2.0 * (i + 1))
                for name in ("attn.proj", "mlp.fc2"):
                    lin = blk.get_submodule(name)
                    assert isinstance(lin, nn.Linear)
                    lin.weight.div_(scale)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """points (B, N, C>=3 or 6) float [xyz metres, rgb 0..1] -> (B, cfg.num_point_tokens, cfg.pc_width).

        Token 0 is the CLS token, token 1 + g the group of the g-th FPS centre (FPS starts at point 0).
        """
        cfg = self.cfg
        if points.ndim != 3 or points.shape[-1] < self.in_channels:
            raise ValueError(f"Uni3DEncoder: points must be (B, N, {self.in_channels}) "
                             f"[xyz{', rgb' if cfg.pc_use_rgb else ''}], got {tuple(points.shape)}")
        dtype = self.encoder2trans.weight.dtype
        pts = points[..., :self.in_channels].float()  # grouping in float32 whatever the model dtype
        patches, centres = group(pts, cfg.pc_groups, cfg.pc_group_size)  # (B,G,K,cin), (B,G,3)
        tokens = self.encoder2trans(self.encoder(patches.to(dtype)))  # (B, G, W)
        b = tokens.shape[0]
        x = torch.cat([self.cls_token.expand(b, -1, -1), tokens], dim=1)
        pos = torch.cat([self.cls_pos.expand(b, -1, -1), self.pos_embed(centres.to(dtype))], dim=1)
        x = x + pos
        for blk in self.visual.blocks:
            x = blk(x)
        if cfg.pc_drop_last_group:
            x = x[:, :-1]  # the official embedding step keeps only the first pc_groups tokens
        return x


def _rename(state: dict) -> tuple[dict, dict[str, str]]:
    """Strip ``module.`` / ``point_encoder.`` prefixes; in a full Uni3D checkpoint, set aside the other parts."""
    if state and all(k.startswith("module.") for k in state):
        state = {k[len("module."):]: v for k, v in state.items()}
    if not any(k.startswith(_PREFIX) for k in state):
        return dict(state), {}
    kept, foreign = {}, {}
    for k, v in state.items():
        if k.startswith(_PREFIX):
            kept[k[len(_PREFIX):]] = v
        else:
            foreign[k] = _FOREIGN
    return kept, foreign


def load_uni3d_weights(encoder: Uni3DEncoder, path: str | Path) -> LoadReport:
    """Load a local Uni3D checkpoint (``point_encoder.*`` keys, or already stripped) into ``encoder`` strictly.

    The file is read weights-only (no code runs). Keys of the timm Eva model that Uni3D never uses
    (:data:`UNUSED_UNI3D_KEYS`) and, in a full checkpoint, the keys outside ``point_encoder.`` are reported in
    ``LoadReport.ignored`` with the reason.

    Raises:
        CheckpointError: unreadable file, or missing / unexpected / wrong-shape keys (all named).
    """
    what = "Uni3D checkpoint"
    state, foreign = _rename(read_state_dict(path, what))
    if not state:
        raise CheckpointError(f"{what}: {path} holds no point-encoder tensors")
    report = strict_load(encoder, state, what, str(path), ignore=UNUSED_UNI3D_KEYS)
    report.ignored.update(foreign)
    return report
