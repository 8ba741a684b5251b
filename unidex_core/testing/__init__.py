"""Test kit for plugin authors: conformance checks and pytest fixtures (``pytest11`` plugin ``unidex``)."""

from unidex_core.testing.conformance import check_hand, check_policy, check_source
from unidex_core.testing.manifests import manifest_plugins

__all__ = ["check_hand", "check_source", "check_policy", "manifest_plugins"]
