"""The policy contract: what a policy plugin provides (next to the hand and source contracts).

A policy plugin registers a :class:`~unidex_core.specs.PolicySpec` (cheap metadata: presets, parameter
counts, inputs, action space, LeRobot type; no torch import). ``spec.load()`` returns a
:class:`PolicyFamily`, and ``family.build(config, normalizer)`` a :class:`PolicyModel` (a
``torch.nn.Module``). Every trainer and evaluator (``unidex train``/``eval``, the LeRobot policy
classes) drives a policy only through these calls, on batches made by
:func:`unidex_core.policy.batch.prepare_batch`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import torch

    from unidex_core.faas import Normalizer

__all__ = ["PolicyConfig", "PolicyFamily", "PolicyModel", "refuse_unknown_options"]


@runtime_checkable
class PolicyConfig(Protocol):
    """A declarative config dataclass with named presets and the recipe fields."""

    preset: str
    chunk_size: int
    target_fps: float | None
    chunk_frame: str
    mask_loss: bool
    lr: float
    betas: tuple[float, float]
    eps: float
    weight_decay: float
    warmup_steps: float
    decay_steps: float
    decay_lr_ratio: float
    schedule: str
    grad_clip_norm: float
    recipe: str

    def to_dict(self) -> dict[str, Any]: ...


class PolicyModel(Protocol):
    """A built policy (a ``torch.nn.Module``)."""

    config: Any

    def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        """Scalar training loss of a prepared batch (masked by ``batch["action_mask"]`` when given)."""
        ...

    def predict_chunk(self, batch: dict[str, Any], generator: torch.Generator | None = None,
                      **options: Any) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk for a prepared batch's observation."""
        ...


class PolicyFamily(Protocol):
    """What ``PolicySpec.load()`` returns."""

    name: str
    config_class: type

    def make_config(self, preset: str = "tiny", **overrides: Any) -> Any: ...

    def config_from_dict(self, d: dict[str, Any]) -> Any: ...

    def build(self, config: Any, normalizer: Normalizer) -> PolicyModel: ...


def refuse_unknown_options(who: str, options: dict[str, Any], valid: tuple[str, ...]) -> None:
    """A policy's ``predict_chunk`` check: ``TypeError`` naming ``who`` when ``options`` holds a key not in
    ``valid``."""
    unknown = set(options) - set(valid)
    if unknown:
        raise TypeError(f"{who} predict_chunk: unknown options {sorted(unknown)} (valid: {', '.join(valid)})")
