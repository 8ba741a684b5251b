"""Pre/post processors of ``unidex_vla``: batching and device only, as every UniDex LeRobot policy type's
(:func:`unidex_core.policy.lerobot.make_unidex_pre_post_processors`: the policy normalises itself).
"""

from __future__ import annotations

from unidex_core.policy.lerobot import make_unidex_pre_post_processors

__all__ = ["make_unidex_vla_pre_post_processors"]

make_unidex_vla_pre_post_processors = make_unidex_pre_post_processors
