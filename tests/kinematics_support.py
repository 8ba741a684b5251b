"""Hands for the mesh, picture and URDF-export tests: every installed hand, plus the template's example.

The example hand (plugins/unidex-hands-example) is loaded from its TOML file when it is not
installed, so these tests always have at least one hand with visual geometry.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import pytest

from hands_support import hands
from unidex_core.specs import HandSpec, load_hand_spec

EXAMPLE_TOML = Path(__file__).resolve().parents[1] / "plugins/unidex-hands-example/src/unidex_hands_example/hand.toml"


@lru_cache(maxsize=1)
def all_hands() -> tuple[HandSpec, ...]:
    specs = list(hands())
    if not any(s.name == "example" for s in specs):
        specs.append(load_hand_spec(EXAMPLE_TOML))
    return tuple(sorted(specs, key=lambda s: s.name))


def hand_side_params() -> list:
    return [pytest.param(s, side, id=f"{s.name}-{side}") for s in all_hands() for side in sorted(s.sides)]


def hand_params() -> list:
    return [pytest.param(s, id=s.name) for s in all_hands()]
