"""HandSpec.resolve_offset, the one rule for which dummy-base offset applies, against the documented precedence
(user override > the hand's entry for the source > its ``default`` entry) and the example hand's TOML values."""

from __future__ import annotations

import pytest

from unidex_core.errors import UnknownNameError
from unidex_core.retarget.config import RetargetConfig
from unidex_core.specs import Offset

# plugins/unidex-hands-example/hand.toml, [sides.right.retarget]
HOT3D = Offset(xyz=(0.01, 0.0, 0.0), rpy=(0.0, 0.0, 1.5708))
DEFAULT = Offset(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0))


def test_the_source_entry_then_the_default(example_spec):
    assert example_spec.resolve_offset("right", "hot3d") == HOT3D
    assert example_spec.resolve_offset("right", "taco") == DEFAULT  # no entry for taco
    assert example_spec.resolve_offset("right") == DEFAULT
    assert example_spec.resolve_offset("left", "hot3d") == DEFAULT  # the left side declares only a default


def test_an_override_wins_even_when_it_is_zero(example_spec):
    user = Offset(xyz=(0.0, 0.02, 0.0), rpy=(0.1, 0.0, 0.0))
    assert example_spec.resolve_offset("right", "hot3d", user) == user
    assert example_spec.resolve_offset("right", "hot3d", Offset()) == Offset()  # not skipped for being zero


def test_retarget_config_uses_the_same_rule(example_spec):
    assert RetargetConfig(hand=example_spec, side="right", source="hot3d").resolved_offset() == HOT3D
    user = Offset(xyz=(0.0, 0.0, 0.01))
    assert RetargetConfig(hand=example_spec, side="right", source="hot3d", offset=user).resolved_offset() == user


def test_an_unknown_side_names_the_valid_ones(example_spec):
    with pytest.raises(UnknownNameError, match="Unknown side 'middle' of hand 'example'.*left, right"):
        example_spec.resolve_offset("middle", "hot3d")
