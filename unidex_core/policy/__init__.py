"""The policy half of UniDex: the contract every policy plugin implements, windows and chunks from UniDex
datasets, the trainer (``unidex train``), the evaluator (``unidex eval``) and the deployment API.

Nothing here is imported by ``unidex list-policies``; the modules import torch when used.
"""

from unidex_core.policy.contract import PolicyConfig, PolicyFamily, PolicyModel

__all__ = ["PolicyConfig", "PolicyFamily", "PolicyModel", "load_runner"]


def load_runner(*args, **kwargs):
    """See :func:`unidex_core.policy.inference.load_runner`."""
    from unidex_core.policy.inference import load_runner as _load

    return _load(*args, **kwargs)
