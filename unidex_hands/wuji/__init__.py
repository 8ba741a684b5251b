"""UniDex hand plugin: the Wuji Hand, left and right, from a declarative TOML spec next to its URDFs."""

from pathlib import Path

from unidex_core import hookimpl
from unidex_core.specs import load_hand_spec


@hookimpl
def register_hands(register):
    register(load_hand_spec(Path(__file__).with_name("hand.toml")))
