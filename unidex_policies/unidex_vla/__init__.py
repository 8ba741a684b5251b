"""UniDex policy plugin: UniDex-VLA, the paper's 3D point-cloud vision-language-action model.

Registration is cheap (no torch import): presets and parameter counts come from :mod:`.config`.
"""

from unidex_core.policy.config import family_spec, policy_plugin_hook
from unidex_core.specs import PolicySpec
from unidex_policies.unidex_vla.config import UniDexVLAConfig, param_counts

_DESCRIPTIONS = {
    "tiny": "tests and the CPU; no external file",
    "small": "tens of millions of parameters; no external file",
    "paper": "the official dimensions: Uni3D-L + Gemma-2B (PaliGemma) + 1024-wide experts",
}


def policy_spec() -> PolicySpec:
    return family_spec(
        UniDexVLAConfig, param_counts, _DESCRIPTIONS,
        display_name="UniDex-VLA",
        description="Uni3D point-cloud encoder + PaliGemma mixture of transformers, flow matching (FAAS chunks)",
        factory="unidex_policies.unidex_vla.policy:FAMILY",
    )


register_policies = policy_plugin_hook(policy_spec)
