"""Pre/post processors of ``unidex_pi0``: batching and device only (the policy normalises state and actions
with the FAAS normaliser, resizes the images and maps them to [-1, 1] itself; see ``processor_unidex_vla``)."""

from __future__ import annotations

from unidex_policies.unidex_vla.processor_unidex_vla import make_unidex_vla_pre_post_processors

__all__ = ["make_unidex_pi0_pre_post_processors"]


def make_unidex_pi0_pre_post_processors(config, dataset_stats=None):
    return make_unidex_vla_pre_post_processors(config, dataset_stats)
