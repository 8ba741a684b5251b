"""What every UniDex policy config shares (pure Python: ``unidex list-policies`` imports it without torch).

A policy's config is a dataclass subclassing :class:`RecipeConfig`. The subclass names its presets and recipes
(class attributes ``PRESETS`` and ``RECIPES``: name -> field values), lists the tuple-valued fields it adds
(``TUPLE_FIELDS``; its bases' are gathered too) and its own consistency checks (:meth:`RecipeConfig.checks`). This
base owns:

- ``preset``: fields left ``None`` take the preset's value; a value given explicitly always wins;
- the training recipe (``recipe`` names one of ``RECIPES``; explicit ``lr`` etc. override it);
- the data fields every trainer reads (``chunk_size``, ``target_fps``, ``chunk_frame``, ``mask_loss``);
- validation with errors that name the policy and the valid choices, and ``to_dict``/``from_dict`` (JSON-safe).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeVar

from unidex_core.hookspecs import RegisterPolicy, hookimpl

if TYPE_CHECKING:
    from unidex_core.specs import PolicySpec

__all__ = ["RecipeConfig", "NativeActionConfig", "CHUNK_FRAMES", "RECIPE_FIELDS", "REFERENCE_NATIVE_DIM",
           "policy_presets", "family_spec", "policy_plugin_hook", "RecipeFamily"]

CHUNK_FRAMES = ("camera", "official")
RECIPE_FIELDS = ("lr", "betas", "eps", "weight_decay", "warmup_steps", "decay_steps", "decay_lr_ratio", "schedule")
"""The fields a recipe sets (``unidex train`` builds AdamW and the schedule from them)."""


FROM_PRESET: Any = None
"""The default of a field that the preset (then the recipe) fills in ``__post_init__``: ``None`` until then. The
field's annotation is its type after that, the type every reader of a built config sees."""


@dataclass
class RecipeConfig:
    """Preset, recipe and data fields of a policy config (module docstring)."""

    policy_name: ClassVar[str] = "policy"
    """Names the policy in error messages."""
    lerobot_type: ClassVar[str] = ""
    """The policy's LeRobot type (``lerobot-train --policy.type=...``): the one owner of the name its spec, family,
    LeRobot config and LeRobot policy class give LeRobot; ``""``: none."""
    inputs: ClassVar[tuple[str, ...]] = ()
    """The observation inputs the policy reads (from ``pointcloud``, ``image``, ``state``, ``language``): the one
    owner of its spec's ``inputs`` and of the dataset features its LeRobot type asks for."""
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = {}
    RECIPES: ClassVar[dict[str, dict[str, Any]]] = {}
    TUPLE_FIELDS: ClassVar[tuple[str, ...]] = ("betas",)
    """Fields stored as tuples (JSON gives lists; ``to_dict`` writes lists): the ones this class adds
    (:meth:`tuple_fields` gathers those of its bases)."""

    preset: str = "tiny"

    chunk_size: int = FROM_PRESET
    """Actions per chunk (the horizon ``H``)."""

    # --- training recipe (``recipe`` names one of RECIPES; explicit fields override it)
    recipe: str = FROM_PRESET
    lr: float = FROM_PRESET
    betas: tuple[float, float] = FROM_PRESET
    eps: float = FROM_PRESET
    weight_decay: float = FROM_PRESET
    warmup_steps: float = FROM_PRESET
    """Steps, or a fraction of the run when < 1."""
    decay_steps: float = FROM_PRESET
    """Steps, or a fraction of the run when <= 1.0 and given as a float."""
    decay_lr_ratio: float = FROM_PRESET
    schedule: str = FROM_PRESET
    grad_clip_norm: float = 1.0

    # --- data
    target_fps: float | None = None
    """Frame rate of the windows (each dataset's stride = its fps / target_fps); ``None`` = the data's own."""
    chunk_frame: str = "camera"
    """``camera``: the chunk's wrists relative to the current wrist, all in the current camera frame
    (SPEC §2). ``official``: each future wrist taken in its own frame's camera (the official code)."""
    mask_loss: bool = True
    """Mask absent hands and unused slots out of the loss (the official losses mask nothing)."""

    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.preset not in self.PRESETS:
            raise ValueError(f"{self.policy_name}: unknown preset '{self.preset}'; valid presets: "
                             f"{', '.join(self.PRESETS)}")
        self.apply_preset()

    def preset_values(self) -> dict[str, Any]:
        """The field values ``preset`` stands for (a subclass may add derived ones)."""
        return dict(self.PRESETS[self.preset])

    def apply_preset(self) -> None:
        """Fill the fields left ``None`` from the preset, then from the recipe; normalise tuples; validate."""
        for k, v in self.preset_values().items():
            if getattr(self, k, None) is None:
                setattr(self, k, v)
        if self.recipe not in self.RECIPES:
            raise ValueError(f"{self.policy_name}: unknown recipe '{self.recipe}'; valid recipes: "
                             f"{', '.join(self.RECIPES)}")
        for k, v in self.RECIPES[self.recipe].items():
            if getattr(self, k) is None:
                setattr(self, k, v)
        for k in self.tuple_fields():
            if getattr(self, k) is not None:
                setattr(self, k, tuple(getattr(self, k)))
        checks = [(self.chunk_frame in CHUNK_FRAMES,
                   f"chunk_frame '{self.chunk_frame}' is not one of: {', '.join(CHUNK_FRAMES)}"), *self.checks()]
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"{self.policy_name}: {msg}")

    def checks(self) -> list[tuple[bool, str]]:
        """``(ok, message)`` consistency checks of the subclass's own fields (run after the preset is applied)."""
        return []

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        for k in self.tuple_fields():
            if k in d:
                d[k] = list(d[k]) if d[k] is not None else None
        return d

    @classmethod
    def tuple_fields(cls) -> tuple[str, ...]:
        """The tuple-valued fields: the ``TUPLE_FIELDS`` of the class and of each of its bases."""
        return tuple(dict.fromkeys(k for c in reversed(cls.__mro__) for k in vars(c).get("TUPLE_FIELDS", ())))

    @classmethod
    def own_field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        names = set(cls.own_field_names())
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"{cls.policy_name} config: unknown fields {unknown}; valid: {sorted(names)}")
        return cls(**d)


ConfigT = TypeVar("ConfigT", bound=RecipeConfig)


class RecipeFamily(Generic[ConfigT]):
    """``make_config`` and ``config_from_dict`` of a policy family
    (:class:`~unidex_core.policy.contract.PolicyFamily`) whose config is the :class:`RecipeConfig` subclass
    ``config_class``; the family adds ``name``, ``lerobot_type`` and ``build``."""

    config_class: type[ConfigT]
    name: str
    """The policy's name: ``config_class.policy_name`` unless the subclass sets it."""
    lerobot_type: str | None
    """``config_class.lerobot_type`` (``None`` for none) unless the subclass sets it."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        config_class = cls.__dict__.get("config_class")
        if config_class is not None:
            if "name" not in cls.__dict__:
                cls.name = config_class.policy_name
            if "lerobot_type" not in cls.__dict__:
                cls.lerobot_type = config_class.lerobot_type or None

    def make_config(self, preset: str = "tiny", **overrides: Any) -> ConfigT:
        return self.config_class(preset=preset, **overrides)

    def config_from_dict(self, d: dict[str, Any]) -> ConfigT:
        return self.config_class.from_dict(d)


def policy_presets(config_class: type[RecipeConfig], param_counts, descriptions: dict[str, str],
                   note: str = "") -> tuple:
    """The :class:`~unidex_core.specs.PolicyPreset` list of a policy's spec: one per ``config_class.PRESETS``
    entry, with its parameter count (``param_counts(config)["total"]``, pure arithmetic), its recipe and
    ``descriptions[name] + note``."""
    from unidex_core.specs import PolicyPreset

    out = []
    for name in config_class.PRESETS:
        cfg = config_class(preset=name)
        if cfg.recipe is None:
            raise ValueError(f"{config_class.__name__}: preset '{name}' names no recipe")
        out.append(PolicyPreset(name=name, parameters=param_counts(cfg)["total"], recipe=cfg.recipe,
                                description=descriptions.get(name, "") + note))
    return tuple(out)


def family_spec(config_class: type[RecipeConfig], param_counts, descriptions: dict[str, str], note: str = "",
                **fields: Any) -> PolicySpec:
    """A policy family's :class:`~unidex_core.specs.PolicySpec`: its ``fields`` (display name, factory ...;
    ``name``, ``lerobot_type`` and ``inputs`` default to ``config_class.policy_name``, ``.lerobot_type`` and
    ``.inputs``, ``action_space`` to the default of the config's ``action_space`` field where it has one, a
    :class:`NativeActionConfig`'s, else the spec's ``faas``) and one preset per ``config_class.PRESETS`` entry
    (:func:`policy_presets` with ``param_counts``, ``descriptions`` and ``note``). What a policy plugin's
    ``register_policies`` hook registers."""
    from unidex_core.specs import PolicySpec

    fields.setdefault("name", config_class.policy_name)
    fields.setdefault("lerobot_type", config_class.lerobot_type or None)
    fields.setdefault("inputs", config_class.inputs)
    space = {f.name: f for f in dataclasses.fields(config_class)}.get("action_space")
    if space is not None:
        fields.setdefault("action_space", space.default)
    return PolicySpec(presets=policy_presets(config_class, param_counts, descriptions, note), **fields)


def policy_plugin_hook(policy_spec: Callable[[], PolicySpec]) -> Callable[[RegisterPolicy], None]:
    """The ``register_policies`` hook of a plugin that provides the one policy family ``policy_spec()`` describes
    (made when the registry calls the hook). In the plugin's module (pluggy finds the hook by its name)::

        register_policies = policy_plugin_hook(policy_spec)
    """

    @hookimpl
    def register_policies(register: RegisterPolicy) -> None:
        register(policy_spec())

    return register_policies


REFERENCE_NATIVE_DIM = 30
"""Native action width the listed parameter counts of native-action policies assume before a dataset fixes it: a
two-sided hand with six independent joints per side (Inspire, the demo dataset): 2 x (9 + 6). The counts of a run
are in its config."""

ACTION_SPACES = ("native", "faas")


@dataclass
class NativeActionConfig(RecipeConfig):
    """A policy that models the hand's own joints (DP, DP3): the action-space fields on top of the recipe.

    ``native`` (the default; the paper's DP and DP3 output the robot's own joint vector) models, per side the
    dataset holds, the 9-D relative wrist and the hand's independent joints (:mod:`unidex_core.policy.native`);
    ``faas`` models the 82-D FAAS chunk. ``hand``/``sides`` name the dataset's hand; ``unidex train`` and
    ``lerobot-train`` fill them from the dataset's metadata (``meta/unidex.json``).
    """

    TUPLE_FIELDS: ClassVar[tuple[str, ...]] = ("sides",)

    action_space: str = "native"
    """``native``: per side the 9-D relative wrist + the hand's independent joints; ``faas``: the 82-D chunk."""
    hand: str | None = None
    """The dataset's hand (native action space); filled from the dataset by ``unidex train``/``lerobot-train``."""
    sides: tuple[str, ...] | None = None
    """The sides the dataset holds (native); default: from the dataset, else all the hand's sides."""
    native_dim: int | None = None
    """Width of the native action vector (set with ``hand``/``sides``)."""

    @property
    def action_dim(self) -> int:
        """Width of the modelled action vector (82 for FAAS; the native width, or the reference before a dataset)."""
        if self.action_space == "faas":
            return 82
        return int(self.native_dim or REFERENCE_NATIVE_DIM)

    def checks(self) -> list[tuple[bool, str]]:
        return [(self.action_space in ACTION_SPACES,
                 f"action_space '{self.action_space}' is not one of: {', '.join(ACTION_SPACES)}")]
