"""UniDex policy plugin: DP3, the 3D Diffusion Policy (Ze et al. 2024) on UniDex point clouds.

Registration is cheap (no torch import): presets and parameter counts come from :mod:`.config`.
"""

from unidex_core.policy.config import family_spec, policy_plugin_hook
from unidex_core.specs import PolicySpec
from unidex_policies.dp3.config import REFERENCE_NATIVE_DIM, DP3Config, param_counts

_DESCRIPTIONS = {
    "tiny": "tests and the CPU: U-Net 32/64, 256 points, recipe short",
    "paper": "the paper's DP3: U-Net 512/1024/2048, 512 points, 64-D point feature, horizon 32, AdamW 1e-4 (batch 32)",
}


def policy_spec() -> PolicySpec:
    return family_spec(
        DP3Config, param_counts, _DESCRIPTIONS, f" (count for a {REFERENCE_NATIVE_DIM}-D native action)",
        display_name="DP3",
        description="3D Diffusion Policy: compact point encoder + state MLP, conditional 1D U-Net, DDPM/DDIM "
                    "(the hand's native joints and wrist; FAAS as an option)",
        factory="unidex_policies.dp3.policy:FAMILY",
    )


register_policies = policy_plugin_hook(policy_spec)
