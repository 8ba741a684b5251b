"""Every installed policy plugin passes the author kit's conformance check (unidex_core.testing.check_policy),
and the kit catches a plugin whose listed parameter count is not its model's."""

from __future__ import annotations

import pytest

pytest.importorskip("torch")

from unidex_core.registry import build_registry  # noqa: E402
from unidex_core.testing import check_policy  # noqa: E402

NAMES = build_registry(discover=True).policies.names()


@pytest.mark.parametrize("name", NAMES)
def test_installed_policy_conforms(unidex_registry, name):
    reg = unidex_registry(discover=True)
    res = check_policy(reg.policies.get(name))
    assert res["parameters"]["tiny"] == reg.policies.get(name).preset("tiny").parameters


def test_the_kit_catches_a_wrong_parameter_count(unidex_registry):
    reg = unidex_registry(discover=True)
    spec = reg.policies.get("unidex-vla")
    wrong = spec.model_copy(update={"presets": tuple(p.model_copy(update={"parameters": p.parameters + 1})
                                                     for p in spec.presets)})
    with pytest.raises(AssertionError, match="parameters, the spec says"):
        check_policy(wrong)


def test_first_party_policies_are_installed():
    assert "unidex-vla" in NAMES
    assert "pi0" in NAMES  # plugins/unidex-policies-pi0
    assert "dp" in NAMES  # plugins/unidex-policies-dp: an image policy (check_policy's batch carries a camera frame)
