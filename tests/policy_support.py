"""The policy tests' datasets come from the author kit (:mod:`unidex_core.testing.policy_data`)."""

from unidex_core.testing.policy_data import episode_arrays, write_policy_dataset  # noqa: F401
