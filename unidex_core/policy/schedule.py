"""Learning-rate schedules of the recipes (official ``CosineDecaySchedule``), clipped to the run's length."""

from __future__ import annotations

import math

__all__ = ["resolve_steps", "lr_multiplier"]


def resolve_steps(value: float, total: int) -> int:
    """``value`` steps, or a fraction of ``total`` when it is a float below or equal to 1; clipped to ``total``."""
    v = float(value)
    n = int(round(v * total)) if (isinstance(value, float) and 0 < v <= 1.0) else int(v)
    return max(0, min(n, total))


def lr_multiplier(step: int, schedule: str, warmup: int, decay: int, final_ratio: float) -> float:
    """Linear warm-up ``0 -> 1`` over ``warmup`` steps, then cosine ``1 -> final_ratio`` by step ``decay``
    (constant after it); ``constant`` ignores decay."""
    if warmup > 0 and step < warmup:
        return (step + 1) / warmup
    if schedule == "constant" or decay <= warmup:
        return 1.0 if schedule == "constant" else (final_ratio if decay <= warmup and step >= decay else 1.0)
    if schedule != "cosine":
        raise ValueError(f"schedule '{schedule}' is not one of: cosine, constant")
    p = min(1.0, (step - warmup) / max(1, decay - warmup))
    return final_ratio + (1.0 - final_ratio) * 0.5 * (1.0 + math.cos(math.pi * p))
