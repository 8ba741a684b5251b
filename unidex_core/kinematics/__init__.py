"""Kinematics of hands: the mimic map, batched FK on torch (lazy), FK in numpy (:mod:`.numpy_fk`).

Nothing heavy is imported here: ``torch``/``pytorch_kinematics``/``yourdfpy`` load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from unidex_core.kinematics.mimic import MimicMap
from unidex_core.kinematics.numpy_fk import fk_numpy, link_poses_numpy

if TYPE_CHECKING:
    from unidex_core.kinematics.model import HandModel

__all__ = ["MimicMap", "fk_numpy", "link_poses_numpy", "load_hand_model", "HandModel"]


def load_hand_model(spec, side, **kwargs) -> HandModel:
    """Build (and cache) the batched kinematic model of ``spec``'s ``side``; see :class:`HandModel`."""
    from unidex_core.kinematics.model import load_hand_model as _load

    return _load(spec, side, **kwargs)


def __getattr__(name):
    if name == "HandModel":
        from unidex_core.kinematics.model import HandModel

        return HandModel
    raise AttributeError(name)
