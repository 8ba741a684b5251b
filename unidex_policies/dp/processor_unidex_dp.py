"""Pre/post processors of ``unidex_dp``: batching and device only, as every UniDex LeRobot policy type's
(:func:`unidex_core.policy.lerobot.make_unidex_pre_post_processors`: the policy normalises itself).
DP also maps the chunk to the hand's native vector and normalises the images itself
(unidex_core.policy.native, .model).
"""

from __future__ import annotations

from unidex_core.policy.lerobot import make_unidex_pre_post_processors

__all__ = ["make_unidex_dp_pre_post_processors"]

make_unidex_dp_pre_post_processors = make_unidex_pre_post_processors
