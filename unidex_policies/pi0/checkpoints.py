"""Import π0 weights as lerobot stores them (``lerobot/pi0_base``'s ``model.safetensors``) from a local path.

Only safetensors are read (never a pickle). Key names are those of lerobot's ``PI0Policy.state_dict()``
(``model.`` prefix optional, as lerobot's own ``from_pretrained`` accepts both), in the current transformers
layout (``paligemma.model.language_model`` / ``.vision_tower`` / ``.multi_modal_projector``) or the older one
(``paligemma.language_model.model`` / ``paligemma.vision_tower`` / ``paligemma.multi_modal_projector``):

==================================================================  =====================================
lerobot key (after ``model.paligemma_with_expert.``)                 ours
==================================================================  =====================================
``paligemma.model.vision_tower.*``                                   ``vision_tower.*`` (SiglipVisionModel)
``paligemma.model.multi_modal_projector.linear.*``                   ``projector.*``
``paligemma.model.language_model.embed_tokens.weight``               ``mot.vlm.embed_tokens.weight``
``paligemma.model.language_model.layers.{i}.*``                      ``mot.vlm.layers.{i}.*``
``gemma_expert.model.layers.{i}.*`` / ``gemma_expert.model.norm.*``   ``mot.action.layers.{i}.*`` / ``.norm.*``
``state_proj``, ``action_in_proj``, ``action_time_mlp_in/out``,        the same names (top level; legacy
``action_out_proj`` (top level, after ``model.``)                     ``time_mlp_in/out`` renamed as lerobot)
==================================================================  =====================================

Unused, with the reason in the report (:data:`UNUSED`): the vlm ``lm_head`` (tied to the token embedding: a
repeat of it; it stands in for ``embed_tokens`` when a file stores the tied tensor once under ``lm_head``), the
vlm's final ``norm`` (π0 reads only the action expert's outputs), the action expert's ``lm_head`` (never used:
the expert produces no tokens) and its ``embed_tokens`` if present. π0_base's state/action projections are
32-D (lerobot's ``max_state_dim``/``max_action_dim``, padded robot vectors); when the config's ``state_dim`` /
``action_dim`` differ (FAAS: 82) those three Linear layers keep their initialisation and are reported, everything
else must match exactly (:func:`unidex_policies.unidex_vla.checkpoints.strict_load`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from unidex_policies.unidex_vla.checkpoints import CheckpointError, LoadReport, strict_load
from unidex_policies.unidex_vla.paligemma import safetensors_entries, safetensors_files

if TYPE_CHECKING:
    import torch

__all__ = ["map_pi0_key", "load_pi0_weights", "UNUSED", "IO_MODULES", "WHAT"]

WHAT = "pi0 weights"
_ROOT = "paligemma_with_expert."
_VLM_LM_HEAD = "paligemma.lm_head."

# (lerobot prefix after ``paligemma_with_expert.``, our prefix)
_RENAMES: tuple[tuple[str, str], ...] = (
    ("paligemma.model.vision_tower.", "vision_tower."),
    ("paligemma.vision_tower.", "vision_tower."),
    ("paligemma.model.multi_modal_projector.linear.", "projector."),
    ("paligemma.multi_modal_projector.linear.", "projector."),
    ("paligemma.model.language_model.embed_tokens.", "mot.vlm.embed_tokens."),
    ("paligemma.language_model.model.embed_tokens.", "mot.vlm.embed_tokens."),
    ("paligemma.model.language_model.layers.", "mot.vlm.layers."),
    ("paligemma.language_model.model.layers.", "mot.vlm.layers."),
    ("gemma_expert.model.layers.", "mot.action.layers."),
    ("gemma_expert.model.norm.", "mot.action.norm."),
)
UNUSED: dict[str, str] = {
    _VLM_LM_HEAD: "vlm lm_head: tied to the token embedding (a repeat of it); pi0 generates no text",
    "paligemma.language_model.lm_head.":
        "vlm lm_head: tied to the token embedding (a repeat of it); pi0 generates no text",
    "paligemma.model.language_model.norm.": "vlm final norm: pi0 reads only the action expert's outputs",
    "paligemma.language_model.model.norm.": "vlm final norm: pi0 reads only the action expert's outputs",
    "gemma_expert.lm_head.": "action expert lm_head: never used (the expert produces no tokens)",
    "gemma_expert.model.embed_tokens.": "action expert token embedding: never used (its inputs are embeddings)",
}
"""lerobot key prefix (after ``paligemma_with_expert.``) -> why it is not loaded."""
IO_MODULES = ("state_proj", "action_in_proj", "action_out_proj")
"""π0's projections of the (padded) robot state and action: they load only when the widths match."""
_HEADS = {"state_proj.": "state_proj.", "action_in_proj.": "action_in_proj.", "action_out_proj.": "action_out_proj.",
          "action_time_mlp_in.": "action_time_mlp_in.", "action_time_mlp_out.": "action_time_mlp_out.",
          "time_mlp_in.": "action_time_mlp_in.", "time_mlp_out.": "action_time_mlp_out."}


def map_pi0_key(key: str) -> tuple[str, str]:
    """A lerobot π0 key -> ``("load", our_name)``, ``("ignore", reason)`` or ``("unexpected", key)``."""
    k = key[len("model."):] if key.startswith("model.") else key
    for pre, ours in _HEADS.items():
        if k.startswith(pre):
            return "load", ours + k[len(pre):]
    if k.startswith(_ROOT):
        rest = k[len(_ROOT):]
        for pre, reason in UNUSED.items():
            if rest.startswith(pre):
                return "ignore", reason
        for pre, ours in _RENAMES:
            if rest.startswith(pre):
                return "load", ours + rest[len(pre):]
    return "unexpected", key


def load_pi0_weights(model, path) -> LoadReport:
    """Load lerobot-format π0 weights from ``path`` (a folder of safetensors or one file) into a
    :class:`~.model.Pi0Model`.

    Returns:
        the :class:`LoadReport`: ``loaded`` (our names), ``ignored`` (checkpoint key -> reason, the IO
        projections included when their widths differ from the config's).
    Raises:
        CheckpointError: a missing path or shard, an unreadable file, two keys for one parameter, or missing /
            unexpected / wrong-shape keys (nothing is copied then).
    """
    from safetensors import safe_open

    path = Path(path)
    state: dict[str, torch.Tensor] = {}
    source: dict[str, str] = {}
    ignored: dict[str, str] = {}
    lm_head = None
    for f, key, load in safetensors_entries(safetensors_files(path, WHAT), WHAT):
        kind, val = map_pi0_key(key)
        if kind == "ignore":
            ignored[key] = val
            if key.split(_ROOT, 1)[-1].startswith(_VLM_LM_HEAD):
                lm_head = (f, key)
            continue
        name = val if kind == "load" else key
        if name in state:
            raise CheckpointError(f"{WHAT}: {path}: keys {source[name]} and {key} both give {name}")
        state[name], source[name] = load(), key
    emb = "mot.vlm.embed_tokens.weight"
    if emb not in state and lm_head is not None:  # the tied tensor stored once, under lm_head
        with safe_open(str(lm_head[0]), framework="pt") as fh:
            state[emb], source[emb] = fh.get_tensor(lm_head[1]), lm_head[1]
        ignored[lm_head[1]] = "vlm lm_head: tied to the token embedding; loaded as mot.vlm.embed_tokens.weight"
    own = model.state_dict()
    keep = []
    for m in IO_MODULES:
        names = [n for n in state if n.startswith(m + ".")]
        if any(n in own and tuple(state[n].shape) != tuple(own[n].shape) for n in names):
            c = model.cfg
            for n in names:
                ignored[source[n]] = (f"{m}: the checkpoint's {tuple(state[n].shape)} does not fit the config's "
                                      f"{tuple(own[n].shape)} (state_dim {c.state_dim}, action_dim {c.action_dim}; "
                                      "pi0_base uses 32-D padded robot vectors): kept at initialisation")
                del state[n]
            keep.append(m + ".")
    report = strict_load(model, state, WHAT, str(path), keep=tuple(keep))
    report.ignored = dict(sorted(ignored.items()))
    return report
