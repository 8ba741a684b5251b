"""UniDex policy plugin: π0 (Black et al. 2024), the 2D vision-language-action baseline of the paper, built on
UniDex-VLA's mixture of transformers with a SigLIP image encoder in place of the point tokens.

Registration is cheap (no torch import): presets and parameter counts come from :mod:`.config`.
"""

from unidex_core.policy.config import family_spec, policy_plugin_hook
from unidex_core.specs import PolicySpec
from unidex_policies.pi0.config import Pi0Config, param_counts

_DESCRIPTIONS = {
    "tiny": "tests and the CPU: 32x32 images, 2-layer 64-wide vlm and expert, the shipped tokenizer, recipe short",
    "paper": "pi0's sizes: SigLIP So400m/14 at 224 + PaliGemma Gemma-2B + Gemma-300M action expert; AdamW 2.5e-5 "
             "(batch 8), 10 denoising steps; needs tokenizer_path (PaliGemma's tokenizer.model)",
}


def policy_spec() -> PolicySpec:
    return family_spec(
        Pi0Config, param_counts, _DESCRIPTIONS,
        display_name="π0",
        description="SigLIP image tokens + PaliGemma mixture of transformers (vlm + action expert), pi0 flow "
                    "matching (Beta time sampling), FAAS chunks; imports lerobot's pi0 weights",
        factory="unidex_policies.pi0.policy:FAMILY",
    )


register_policies = policy_plugin_hook(policy_spec)
