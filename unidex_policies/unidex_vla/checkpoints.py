"""Strict, code-free loading of external weights (Uni3D ``.pt``, PaliGemma ``.safetensors``) from local paths.

Nothing here executes code from a file: ``.pt``/``.pth``/``.bin`` files are read with
``torch.load(weights_only=True)`` (tensors and plain containers only) and safetensors with ``safetensors``.
A mismatch raises :class:`CheckpointError` naming the file and every missing, unexpected and
wrong-shape key, so a user sees at once whether the checkpoint is the one the config expects.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["CheckpointError", "LoadReport", "read_state_dict", "strict_load"]


class CheckpointError(ValueError):
    """A checkpoint that cannot be read, or whose keys or shapes do not match the model."""


@dataclass
class LoadReport:
    path: str
    loaded: list[str] = field(default_factory=list)
    ignored: dict[str, str] = field(default_factory=dict)
    """Checkpoint key -> why it is not used (e.g. the image tower PaliGemma carries)."""

    def to_dict(self) -> dict:
        return {"path": self.path, "loaded": len(self.loaded), "ignored": dict(self.ignored)}


def read_state_dict(path: str | Path, what: str) -> dict:
    """Tensors of a local checkpoint file, or of every ``*.safetensors`` file in a folder.

    Raises:
        CheckpointError: the path is missing, or the file cannot be read as weights only.
    """
    import torch

    p = Path(path)
    if p.is_dir():
        files = sorted(p.glob("*.safetensors"))
        if not files:
            raise CheckpointError(f"{what}: no *.safetensors file in folder {p}")
    elif p.is_file():
        files = [p]
    else:
        raise CheckpointError(f"{what}: {p} does not exist (weights are only read from local paths)")
    out: dict = {}
    for f in files:
        if f.suffix == ".safetensors":
            from safetensors.torch import load_file

            try:
                out.update(load_file(str(f)))
            except Exception as err:  # noqa: BLE001 - report any reader failure with the file name
                raise CheckpointError(f"{what}: cannot read safetensors file {f}: {err}") from err
        else:
            try:
                obj = torch.load(str(f), map_location="cpu", weights_only=True)
            except Exception as err:  # noqa: BLE001 - includes pickles that try to run code
                raise CheckpointError(f"{what}: {f} is not a weights-only checkpoint (refused: {err})") from err
            out.update(_tensors_of(obj, f, what))
    return out


def _tensors_of(obj, f: Path, what: str) -> dict:
    import torch

    if isinstance(obj, Mapping):
        for key in ("state_dict", "model", "module"):
            if key in obj and isinstance(obj[key], Mapping):
                obj = obj[key]
                break
        tensors = {str(k): v for k, v in obj.items() if isinstance(v, torch.Tensor)}
        if tensors:
            return tensors
    raise CheckpointError(f"{what}: {f} holds no tensor dictionary (keys 'state_dict', 'model', 'module' or tensors)")


def strict_load(module, state: Mapping, what: str, path: str, ignore: Mapping[str, str] | None = None,
                keep: tuple[str, ...] = ()) -> LoadReport:
    """Copy ``state`` into ``module`` strictly.

    Args:
        state: checkpoint key -> tensor, already renamed to the module's key names.
        ignore: key prefix -> reason; checkpoint keys under such a prefix are reported as ignored, not unexpected.
        keep: prefixes of the module's own keys that the checkpoint may lack (they keep their values; the
            caller reports why).

    Raises:
        CheckpointError: naming the missing, unexpected and wrong-shape keys (nothing is copied then).
    """
    import torch

    ignore = dict(ignore or {})
    own = module.state_dict()
    report = LoadReport(str(path))
    use: dict = {}
    unexpected, wrong = [], []
    for k, v in state.items():
        reason = next((r for pre, r in ignore.items() if k.startswith(pre)), None)
        if reason is not None:
            report.ignored[k] = reason
        elif k not in own:
            unexpected.append(k)
        elif tuple(own[k].shape) != tuple(v.shape):
            wrong.append(f"{k}: checkpoint {tuple(v.shape)} vs model {tuple(own[k].shape)}")
        else:
            use[k] = v
    missing = sorted(k for k in own if k not in use and k not in {w.split(":")[0] for w in wrong}
                     and not _is_buffer_ok(module, k) and not k.startswith(tuple(keep)))
    if missing or unexpected or wrong:
        parts = []
        for name, keys in (("missing", missing), ("unexpected", sorted(unexpected)), ("wrong shape", wrong)):
            if keys:
                shown = ", ".join(keys[:12]) + (f" ... (+{len(keys) - 12} more)" if len(keys) > 12 else "")
                parts.append(f"{len(keys)} {name}: {shown}")
        raise CheckpointError(f"{what}: {path} does not match the model ({'; '.join(parts)})")
    with torch.no_grad():
        for k, v in use.items():
            own[k].copy_(v.to(own[k].dtype))
    report.loaded = sorted(use)
    return report


def _is_buffer_ok(module, key: str) -> bool:
    """BatchNorm's ``num_batches_tracked`` may be absent from older checkpoints."""
    return key.endswith("num_batches_tracked")
