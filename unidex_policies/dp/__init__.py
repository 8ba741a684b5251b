"""UniDex policy plugin: DP, Diffusion Policy (Chi et al. 2023) as LeRobot implements it, on UniDex images.

An adapter: the network is LeRobot's own ``DiffusionModel``; the plugin feeds it UniDex batches and maps the hand's
native action space to and from FAAS. Registration is cheap (no torch import): presets and parameter counts come
from :mod:`.config`.
"""

from unidex_core.policy.config import family_spec, policy_plugin_hook
from unidex_core.specs import PolicySpec
from unidex_policies.dp.config import REFERENCE_NATIVE_DIM, DPConfig, param_counts

_DESCRIPTIONS = {
    "tiny": "tests and the CPU: ResNet-18 on 64x64 images, U-Net 64/128, sample prediction, recipe short",
    "paper": "the paper's DP: ResNet-18 (random init, GroupNorm) on 224x224, U-Net 512/1024/2048, horizon 32, "
             "AdamW 1e-4 (batch 32)",
}


def policy_spec() -> PolicySpec:
    return family_spec(
        DPConfig, param_counts, _DESCRIPTIONS, f" (count for a {REFERENCE_NATIVE_DIM}-D native action, one camera)",
        display_name="DP",
        description="Diffusion Policy (LeRobot's DiffusionModel): ResNet + spatial-softmax image encoder and state, "
                    "conditional 1D U-Net, DDPM (the hand's native joints and wrist; FAAS as an option)",
        factory="unidex_policies.dp.policy:FAMILY",
    )


register_policies = policy_plugin_hook(policy_spec)
