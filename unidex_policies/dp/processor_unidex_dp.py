"""Pre/post processors of ``unidex_dp``: batching and device only.

Normalisation is not done here: UniDex policies normalise with the FAAS normaliser of the registered hands'
joint limits (stored in the checkpoint) after re-expressing the action chunk in the current camera frame, inside
the policy (unidex_core.policy.batch); DP then maps it to the hand's native vector and normalises the images
itself (unidex_core.policy.native, .model).
"""

from __future__ import annotations

from lerobot.processor import make_default_policy_processor_steps, make_policy_processor_pipelines

__all__ = ["make_unidex_dp_pre_post_processors"]


def make_unidex_dp_pre_post_processors(config, dataset_stats=None):
    s = make_default_policy_processor_steps(config, None, normalizer_device=config.device)
    return make_policy_processor_pipelines(input_steps=[s.add_batch_dim, s.to_device], output_steps=[s.to_cpu])
