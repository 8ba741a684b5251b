"""Shared pieces of the LeRobot policy types of UniDex policies (``lerobot-train --policy.type=unidex_*``).

Each UniDex policy plugin ships a ``lerobot_policy_<type>`` distribution (LeRobot discovers third-party
policies by that distribution-name prefix) whose config class subclasses both LeRobot's
``PreTrainedConfig`` and the policy's own config dataclass; the helpers here keep the recipe, the delta
indices and the batch preparation identical to ``unidex train``.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, cast

import torch

from unidex_core.policy.batch import ChunkSpec, prepare_batch, prepare_observation
from unidex_core.policy.chunks import absolute_chunk
from unidex_core.policy.config import RecipeConfig
from unidex_core.policy.schedule import lr_multiplier, resolve_steps

__all__ = ["UniDexRecipeSchedulerConfig", "optimizer_preset", "scheduler_preset", "make_unidex_pre_post_processors",
           "own_fields", "chunk_spec",
           "UniDexLeRobotConfigMixin",
           "UniDexLeRobotMixin", "REQUIRED_FEATURES"]

REQUIRED_FEATURES = ("observation.state", "observation.faas_mask", "observation.T_world_camera")

try:
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.configs.types import NormalizationMode
    from lerobot.optim.optimizers import AdamWConfig
    from lerobot.optim.schedulers import LRSchedulerConfig
except ImportError as err:  # pragma: no cover
    raise ImportError("the LeRobot policy types of UniDex need lerobot >= 0.5 (Python >= 3.12)") from err


# registered once: a re-imported module takes the registered class (mypy checks the definition)
if TYPE_CHECKING or "unidex_recipe" not in LRSchedulerConfig.get_known_choices():

    @LRSchedulerConfig.register_subclass("unidex_recipe")
    @dataclass
    class UniDexRecipeSchedulerConfig(LRSchedulerConfig):
        """The recipes' schedule (warm-up, then cosine to ``decay_lr_ratio`` or constant), as ``unidex train``."""

        num_warmup_steps: float | None = 0
        num_decay_steps: float = 1.0
        decay_lr_ratio: float = 0.1
        schedule: str = "cosine"

        def build(self, optimizer, num_training_steps: int):
            warm = resolve_steps(self.num_warmup_steps or 0, num_training_steps)
            decay = resolve_steps(self.num_decay_steps, num_training_steps)
            return torch.optim.lr_scheduler.LambdaLR(
                optimizer, lambda s: lr_multiplier(s, self.schedule, warm, decay, self.decay_lr_ratio))
else:  # pragma: no cover - module re-imported
    UniDexRecipeSchedulerConfig = LRSchedulerConfig.get_choice_class("unidex_recipe")


def optimizer_preset(cfg) -> AdamWConfig:
    return AdamWConfig(lr=cfg.lr, betas=tuple(cfg.betas), eps=cfg.eps, weight_decay=cfg.weight_decay,
                       grad_clip_norm=cfg.grad_clip_norm)


def scheduler_preset(cfg):
    return UniDexRecipeSchedulerConfig(num_warmup_steps=cfg.warmup_steps, num_decay_steps=cfg.decay_steps,
                                       decay_lr_ratio=cfg.decay_lr_ratio, schedule=cfg.schedule)


def make_unidex_pre_post_processors(config, dataset_stats=None):
    """The pre/post processors of every UniDex LeRobot policy type: batching and device only, ``dataset_stats``
    unused. Normalisation is not done here: a UniDex policy normalises the state and actions with the FAAS
    normaliser of the registered hands' joint limits (identical for every dataset, stored in the checkpoint) after
    re-expressing the action chunk in the current camera frame (:mod:`unidex_core.policy.batch`), and its images,
    itself. Each type's ``processor_<type>`` module names it ``make_<type>_pre_post_processors`` (LeRobot's
    factory finds it by that name)."""
    from lerobot.processor import make_default_policy_processor_steps, make_policy_processor_pipelines

    s = make_default_policy_processor_steps(config, None, normalizer_device=config.device)
    return make_policy_processor_pipelines(input_steps=[s.add_batch_dim, s.to_device], output_steps=[s.to_cpu])


def own_fields(lerobot_cfg, own_class) -> Any:
    """The policy's own config (``own_class``) holding the field values of a LeRobot config instance."""
    names = [f.name for f in dataclasses.fields(own_class)]
    return own_class.from_dict({n: getattr(lerobot_cfg, n) for n in names})


def chunk_spec(cfg) -> ChunkSpec:
    if cfg.chunk_frame != "camera":
        raise ValueError(f"chunk_frame '{cfg.chunk_frame}' needs per-step camera poses that lerobot-train does not "
                         "window; use `unidex train` for the official convention")
    return ChunkSpec(cfg.chunk_size, int(getattr(cfg, "frame_stride", 1)), cfg.chunk_frame, cfg.mask_loss)


class UniDexLeRobotMixin:
    """``forward``/``predict_action_chunk``/``select_action``/``reset`` of a LeRobot policy around a UniDex one.

    The subclass sets ``self.inner`` (the UniDex policy module) and ``self.chunk`` (:class:`ChunkSpec`).
    ``predict_action_chunk`` returns absolute FAAS ``(B, H, 82)``: wrists in the current camera frame.
    """

    inner: Any
    chunk: ChunkSpec
    config: Any  # the LeRobot config (PreTrainedPolicy's)

    if TYPE_CHECKING:  # from torch.nn.Module, through PreTrainedPolicy
        def parameters(self, recurse: bool = True) -> Iterator[torch.nn.Parameter]: ...

    unidex_family: ClassVar[Any] = None
    """The UniDex policy family the LeRobot policy wraps (the plugin's ``FAMILY``), built by ``__init__``."""

    def __init__(self, config, dataset_meta=None, **kwargs) -> None:
        cast(Any, super()).__init__(config)  # PreTrainedPolicy's: the mixin comes first in the policy's bases
        self.init_unidex(config, self.unidex_family, dataset_meta)

    def init_unidex(self, config, family, dataset_meta=None) -> None:
        """Build the UniDex policy of a LeRobot config (call after ``PreTrainedPolicy.__init__``).

        A family with ``configure_for_data`` (a native-action policy needs the dataset's hand) reads the dataset's
        ``meta/unidex.json`` through LeRobot's ``dataset_meta`` (``lerobot-train``) or keeps what the config already
        holds (``from_pretrained``); fields the build fills (the native sides and width) go back into the config, so
        they are saved in ``config.json``.
        """
        from unidex_core.policy.native import lerobot_dataset_unidex_meta
        from unidex_core.policy.train import make_normalizer

        config.validate_features()
        configure = getattr(family, "configure_for_data", None)
        if configure is not None:
            configure(config, [lerobot_dataset_unidex_meta(dataset_meta)] if dataset_meta is not None else [])
        own = config.to_unidex()
        self.inner = family.build(own, make_normalizer())
        for f in dataclasses.fields(own):
            if getattr(config, f.name) != getattr(own, f.name):
                setattr(config, f.name, getattr(own, f.name))
        self.chunk = chunk_spec(config)
        self.reset()

    def forward(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict]:
        prepared = prepare_batch(batch, self.inner.normalizer, self.chunk)
        loss = self.inner.loss(prepared)
        return loss, {"loss": float(loss.detach())}

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Any], **kwargs: Any) -> torch.Tensor:
        obs = prepare_observation(batch, self.inner.normalizer)
        rel = self.inner.predict_chunk(obs, **kwargs)
        return absolute_chunk(self.inner.normalizer.unnormalize(rel), obs["state_raw"])

    @torch.no_grad()
    def select_action(self, batch: dict[str, Any], **kwargs: Any) -> torch.Tensor:
        if not getattr(self, "_queue", None):
            chunk = self.predict_action_chunk(batch, **kwargs)  # (B, H, 82)
            self._queue = deque(chunk.transpose(0, 1)[: self.config.n_action_steps])
        return self._queue.popleft()

    def reset(self) -> None:
        self._queue = deque()

    def get_optim_params(self):
        return [p for p in self.parameters() if p.requires_grad]


def _identity_normalization() -> dict:
    return {"VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY}


@dataclass
class UniDexLeRobotConfigMixin:
    """The LeRobot ``PreTrainedConfig`` fields and methods every UniDex policy type shares (put it first in the
    bases: ``class XLeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, XConfig)``).

    ``unidex_config_class`` is the policy's own config dataclass, the subclass's base that is a
    :class:`~unidex_core.policy.config.RecipeConfig` (whose fields it inherits); the subclass sets its own
    ``n_action_steps`` (actions of a chunk that ``select_action`` executes before the next prediction). The
    config's ``inputs`` name the dataset features it asks for: ``pointcloud`` an ``observation.pointcloud``,
    ``image`` at least one ``observation.images.<camera>`` video feature, and one per name in the config's
    ``cameras`` when it has that field.
    """

    unidex_config_class: ClassVar[type[RecipeConfig]]

    frame_stride: int = 1
    """Frames between chunk steps (LeRobot does not know the dataset's fps when it builds windows)."""
    extra: dict = field(default_factory=dict)
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=_identity_normalization)
    """Identity in LeRobot's processors: a UniDex policy normalises the state and actions with the FAAS
    normaliser, and its images, itself."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = [b for b in cls.__bases__ if issubclass(b, RecipeConfig) and not issubclass(b, PreTrainedConfig)]
        if own:  # else a subclass of a UniDex LeRobot config: its parent's
            cls.unidex_config_class = own[0]

    def __post_init__(self) -> None:
        PreTrainedConfig.__post_init__(self)
        self.unidex_config_class.__post_init__(cast(RecipeConfig, self))  # the concrete class is one

    @property
    def observation_delta_indices(self) -> None:
        return None  # the current frame only: a window would drag every point cloud along (docs/policies.md)

    @property
    def action_delta_indices(self) -> list[int]:
        return chunk_spec(self).action_delta_indices()

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self):
        return optimizer_preset(self)

    def get_scheduler_preset(self):
        return scheduler_preset(self)

    def validate_features(self) -> None:
        feats = dict(getattr(self, "input_features", None) or {})
        points, images = ("pointcloud" in self.unidex_config_class.inputs, "image" in self.unidex_config_class.inputs)
        need = (*REQUIRED_FEATURES, *(("observation.pointcloud",) if points else ()))
        missing = [k for k in need if k not in feats]
        kind = getattr(self, "type", type(self).__name__)
        if images and not any(k.startswith("observation.images.") for k in feats):
            missing.append("observation.images.<camera>")
        if missing:
            extra = [w for w, need_it in ((" with point clouds", points), (" with --images", images)) if need_it]
            raise ValueError(f"{kind} needs the dataset features {missing} (a UniDex dataset from "
                             "`unidex convert`" + " and".join(extra) + " has them)")
        cameras = tuple(getattr(self, "cameras", None) or ()) if images else ()
        absent = [f"observation.images.{c}" for c in cameras if f"observation.images.{c}" not in feats]
        if absent:
            have = sorted(k for k in feats if k.startswith("observation.images."))
            raise ValueError(f"{kind}: cameras {list(cameras)} need the dataset features {absent}; the dataset has "
                             f"{have or 'no images: convert with --images'} (set --policy.cameras)")
        if "action" not in (getattr(self, "output_features", None) or {}):
            raise ValueError(f"{kind} needs an 'action' feature")

    def to_unidex(self):
        """The policy's own config holding this config's field values."""
        return own_fields(self, self.unidex_config_class)
