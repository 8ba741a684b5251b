"""Feature specs of a UniDex dataset and their LeRobot v3.0 / Arrow / Hugging Face encodings.

A feature is a per-frame array with a fixed ``dtype`` and ``shape`` (no batch axis). The LeRobot
``features`` dict (``meta/info.json``) maps each name to ``{"dtype", "shape", "names"}``; the data
parquet stores each feature in the Arrow type that LeRobot's reader (Hugging Face ``datasets``)
expects:

===========  ==============================  =========================================
shape        Arrow type                      HF feature (parquet ``huggingface`` meta)
===========  ==============================  =========================================
``(1,)``     scalar (``float``, ``int64``)   ``Value``
``(D,)``     ``fixed_size_list<T>[D]``        ``List(Value, length=D)``
``(A, B)``   ``list<list<T>>`` + extension   ``Array2D(shape, dtype)``
===========  ==============================  =========================================

Up to 5-D features map to ``Array2D`` .. ``Array5D`` in the same way. ``dtype: "video"`` features
(``(H, W, 3)`` uint8 frames, names ``["height", "width", "channels"]``, an ``info`` block) are not in
the data parquet: they are MP4 files (:mod:`unidex_core.exchange.video`). ``image`` (PNG in
parquet) is not written.

The UniDex features (SPEC §7):

- ``observation.state`` float32 (82,): the FAAS state of the frame, wrists ``T_camera_wrist`` in the
  frame's own camera (OpenCV);
- ``action`` float32 (82,): the FAAS target of the frame, the next frame's state with each wrist in the
  **world** frame (``T_world_wrist``; a side absent there holds its last pose), so that an action chunk
  can be expressed in the current camera from the ``action`` window and the current frame alone
  (docs/policies.md); names from :func:`unidex_core.faas.dim_names`;
- ``observation.T_world_camera`` float32 (9,): the pose of the frame's camera in the world, as a FAAS
  9-D pose (6-D rotation by columns, then translation); written by ``unidex convert``;
- ``observation.faas_mask`` bool (82,): the FAAS slot mask of the frame (which dims the hand drives,
  and which hands are present);
- ``observation.pointcloud`` float32 (N, 6): xyz in metres + rgb in [0, 1], names
  ``["point", "xyzrgb"]`` (2-D: LeRobot reads it, but its dataset *merge* tools crash on 2-D
  features, huggingface/lerobot#2445; see docs/dataset.md);
- ``retarget.residual_mm`` float32 (10,): per-fingertip retargeting residual in mm, flattened
  ``(side, finger)`` in FAAS side order (right, left) x (thumb .. little), NaN where the side is
  absent or the hand lacks the finger (1-D on purpose, so merge tools keep working);
- ``retarget.converged`` bool (2,): whether the solver converged, per side (right, left);
- ``observation.images.<camera>`` video (H, W, 3) (``unidex convert --images``): the egocentric colour
  frame after visual alignment; ``observation.images.<camera>_raw`` the source frame (``--raw-images``).

The writer adds LeRobot's five defaults itself: ``timestamp`` float32, ``frame_index``,
``episode_index``, ``index``, ``task_index`` int64, all of shape (1,).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from unidex_core import faas
from unidex_core.errors import SpecError

__all__ = [
    "STATE",
    "ACTION",
    "FAAS_MASK",
    "POINTCLOUD",
    "CAMERA_POSE",
    "RESIDUAL",
    "CONVERGED",
    "DEFAULT_KEYS",
    "SUPPORTED_DTYPES",
    "POINTCLOUD_CHANNELS",
    "FeatureSpec",
    "default_features",
    "faas_features",
    "residual_names",
    "lerobot_features",
    "feature_specs",
    "arrow_type",
    "arrow_schema",
    "hf_features_json",
    "video_feature",
    "VIDEO_NAMES",
]

STATE = "observation.state"
ACTION = "action"
FAAS_MASK = "observation.faas_mask"
POINTCLOUD = "observation.pointcloud"
CAMERA_POSE = "observation.T_world_camera"
RESIDUAL = "retarget.residual_mm"
CONVERGED = "retarget.converged"

DEFAULT_KEYS: tuple[str, ...] = ("timestamp", "frame_index", "episode_index", "index", "task_index")
"""LeRobot's per-frame bookkeeping columns; written by the writer, never given by the caller."""

SUPPORTED_DTYPES: tuple[str, ...] = (
    "bool", "uint8", "int8", "int16", "int32", "int64", "uint16", "uint32", "float16", "float32", "float64",
)
VIDEO_DTYPE = "video"
VIDEO_NAMES: list[str] = ["height", "width", "channels"]
POINTCLOUD_CHANNELS: tuple[str, ...] = ("x", "y", "z", "r", "g", "b")
POSE9_NAMES: list[str] = ["r00", "r10", "r20", "r01", "r11", "r21", "tx", "ty", "tz"]
"""Entries of a FAAS 9-D pose: the first two rotation columns, then the translation."""
_ARROW_EXT_NAME = "datasets.features.features.Array{n}DExtensionType"


@dataclass(frozen=True)
class FeatureSpec:
    """One per-frame feature: name, numpy dtype string, shape (no batch axis), optional names.

    ``names`` is free-form as in LeRobot: ``None``, one name per element of a 1-D feature, a list of
    axis names, or a dict. A ``"video"`` feature has shape ``(H, W, 3)`` (uint8 frames) and an
    ``info`` block (:func:`unidex_core.exchange.video.video_info`).
    """

    name: str
    dtype: str
    shape: tuple[int, ...]
    names: Any = field(default=None, compare=False)
    info: Any = field(default=None, compare=False)

    def __post_init__(self) -> None:
        shape = tuple(int(s) for s in self.shape)
        object.__setattr__(self, "shape", shape)
        where = f"feature '{self.name}'"
        problems = []
        if not isinstance(self.name, str) or not self.name or "/" in self.name:
            problems.append(f"name {self.name!r} must be a non-empty string without '/'")
        if self.dtype == VIDEO_DTYPE:
            if len(shape) != 3 or shape[2] != 3:
                problems.append(f"a video feature has shape (height, width, 3), got {shape}")
        elif self.dtype not in SUPPORTED_DTYPES:
            problems.append(f"dtype {self.dtype!r} is not supported; choose one of {', '.join(SUPPORTED_DTYPES)} "
                            "or 'video' (image features are not written by unidex)")
        if not 1 <= len(shape) <= 5 or any(s < 1 for s in shape):
            problems.append(f"shape {shape} must have 1 to 5 positive dimensions")
        if (isinstance(self.names, list) and len(shape) == 1 and shape[0] > 1
                and len(self.names) != shape[0]):
            problems.append(f"names has {len(self.names)} entries, shape {shape} needs {shape[0]}")
        if problems:
            raise SpecError(where, problems)

    @property
    def is_video(self) -> bool:
        return self.dtype == VIDEO_DTYPE

    @property
    def np_dtype(self) -> np.dtype:
        """The frames' numpy dtype (uint8 for a video)."""
        return np.dtype("uint8") if self.is_video else np.dtype(self.dtype)

    @property
    def stats_spec(self) -> FeatureSpec:
        """The spec its statistics are kept in: itself, or float32 ``(3,)`` for a video (LeRobot stores a
        video's per-channel stats in [0, 1] with shape ``(3, 1, 1)``)."""
        return FeatureSpec(self.name, "float32", (3,)) if self.is_video else self

    @property
    def stats_shape(self) -> tuple[int, ...]:
        """The shape of each statistic (but ``count``) in stats.json and the episodes table."""
        return (3, 1, 1) if self.is_video else (self.shape[-1],)

    @property
    def is_scalar(self) -> bool:
        """Shape ``(1,)``: stored as a plain column, read back by LeRobot as a 0-d tensor."""
        return self.shape == (1,)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def to_lerobot(self) -> dict:
        """The ``meta/info.json`` entry: ``{"dtype", "shape", "names"}``."""
        names = self.names
        if isinstance(names, tuple):
            names = list(names)
        out = {"dtype": self.dtype, "shape": list(self.shape), "names": names}
        if self.info is not None:
            out["info"] = self.info
        return out

    @classmethod
    def from_lerobot(cls, name: str, entry: Mapping) -> FeatureSpec:
        """Parse one ``meta/info.json`` feature entry."""
        try:
            return cls(name, str(entry["dtype"]), tuple(entry["shape"]), entry.get("names"), entry.get("info"))
        except (KeyError, TypeError) as err:
            raise SpecError(f"feature '{name}'", f"expected keys dtype, shape, names; got {dict(entry)!r}") from err


def default_features() -> dict[str, FeatureSpec]:
    """LeRobot's five default features, in LeRobot's order."""
    out = {"timestamp": FeatureSpec("timestamp", "float32", (1,))}
    for key in DEFAULT_KEYS[1:]:
        out[key] = FeatureSpec(key, "int64", (1,))
    return out


def residual_names() -> list[str]:
    """``right.thumb`` .. ``left.little``: the 10 entries of ``retarget.residual_mm``."""
    return [f"{side}.{finger}" for side in faas.SIDE_ORDER for finger in faas.FINGERS]


def faas_features(pointcloud_points: int | None = None, residuals: bool = True,
                  camera_pose: bool = False) -> list[FeatureSpec]:
    """The UniDex features (module docstring); ``pointcloud_points=N`` adds the (N, 6) point cloud,
    ``camera_pose`` the per-frame ``observation.T_world_camera``."""
    names = faas.dim_names()
    specs = [
        FeatureSpec(STATE, "float32", (faas.DIM,), names),
        FeatureSpec(ACTION, "float32", (faas.DIM,), names),
        FeatureSpec(FAAS_MASK, "bool", (faas.DIM,), names),
    ]
    if camera_pose:
        specs.append(FeatureSpec(CAMERA_POSE, "float32", (faas.WRIST_DIM,), POSE9_NAMES))
    if pointcloud_points is not None:
        if int(pointcloud_points) < 1:
            raise SpecError("feature 'observation.pointcloud'", f"points={pointcloud_points} must be >= 1")
        specs.append(FeatureSpec(POINTCLOUD, "float32", (int(pointcloud_points), 6), ["point", "xyzrgb"]))
    if residuals:
        specs.append(FeatureSpec(RESIDUAL, "float32", (2 * len(faas.FINGERS),), residual_names()))
        specs.append(FeatureSpec(CONVERGED, "bool", (2,), list(faas.SIDE_ORDER)))
    return specs


def video_feature(name: str, height: int, width: int, fps: int, encoder=None) -> FeatureSpec:
    """A ``"video"`` feature of ``(height, width, 3)`` frames encoded with ``encoder``
    (default :func:`unidex_core.exchange.video.default_encoder`)."""
    from unidex_core.exchange.video import default_encoder, video_info

    enc = encoder if encoder is not None else default_encoder()
    return FeatureSpec(name, VIDEO_DTYPE, (int(height), int(width), 3), list(VIDEO_NAMES),
                       video_info(height, width, fps, enc))


def feature_specs(features: Iterable[FeatureSpec] | Mapping[str, Any]) -> dict[str, FeatureSpec]:
    """Normalise user features (specs, or a LeRobot-style dict) to ``{name: FeatureSpec}``.

    Defaults (``timestamp`` ...) in the input are checked and dropped: the writer adds them.
    """
    if isinstance(features, Mapping):
        items = [v if isinstance(v, FeatureSpec) else FeatureSpec.from_lerobot(k, v) for k, v in features.items()]
    else:
        items = list(features)
    out: dict[str, FeatureSpec] = {}
    defaults = default_features()
    for spec in items:
        if not isinstance(spec, FeatureSpec):
            raise SpecError("features", f"expected FeatureSpec items, got {type(spec).__name__}")
        if spec.name in defaults:
            if (spec.dtype, spec.shape) != (defaults[spec.name].dtype, defaults[spec.name].shape):
                raise SpecError(f"feature '{spec.name}'", "is a LeRobot default column written by the writer; "
                                f"it must be {defaults[spec.name].dtype} (1,) or left out")
            continue
        if spec.name in out:
            raise SpecError(f"feature '{spec.name}'", "declared twice")
        if spec.name == "task":
            raise SpecError("feature 'task'", "is reserved: pass the task string to commit(task)")
        out[spec.name] = spec
    if not out:
        raise SpecError("features", "no feature declared")
    return out


def lerobot_features(features: Iterable[FeatureSpec] | Mapping[str, Any], include_defaults: bool = True) -> dict:
    """The ``features`` dict of ``meta/info.json`` (user features first, then the five defaults)."""
    specs = dict(feature_specs(features))
    if include_defaults:
        specs.update(default_features())
    return {name: spec.to_lerobot() for name, spec in specs.items()}


# --- Arrow / Hugging Face encodings --------------------------------------------------------------
def _pa_scalar(dtype: str):
    import pyarrow as pa

    return pa.from_numpy_dtype(np.dtype(dtype))


def arrow_type(spec: FeatureSpec):
    """The Arrow storage type of ``spec`` in the data parquet (see the module table)."""
    import pyarrow as pa

    base = _pa_scalar(spec.dtype)
    if spec.is_scalar:
        return base
    if len(spec.shape) == 1:
        return pa.list_(base, spec.shape[0])
    t = base
    for _ in spec.shape:
        t = pa.list_(t)
    return t


def arrow_field(spec: FeatureSpec):
    """An Arrow field; N-D features carry the HF ``ArrayND`` extension metadata, as LeRobot writes them."""
    import pyarrow as pa

    meta = None
    if len(spec.shape) >= 2:
        meta = {
            b"ARROW:extension:name": _ARROW_EXT_NAME.format(n=len(spec.shape)).encode(),
            b"ARROW:extension:metadata": json.dumps([list(spec.shape), spec.dtype]).encode(),
        }
    return pa.field(spec.name, arrow_type(spec), metadata=meta)


def _hf_feature(spec: FeatureSpec) -> dict:
    value = {"dtype": spec.dtype, "_type": "Value"}
    if spec.is_scalar:
        return value
    if len(spec.shape) == 1:
        return {"feature": value, "length": spec.shape[0], "_type": "List"}
    return {"shape": list(spec.shape), "dtype": spec.dtype, "_type": f"Array{len(spec.shape)}D"}


def hf_features_json(specs: Mapping[str, FeatureSpec]) -> dict:
    """The parquet schema's ``huggingface`` metadata (HF ``datasets`` >= 4 spelling)."""
    return {"info": {"features": {name: _hf_feature(spec) for name, spec in specs.items()}}}


def arrow_schema(specs: Mapping[str, FeatureSpec], with_defaults: bool = True):
    """The data parquet schema: user features, then the defaults, with the HF metadata."""
    import pyarrow as pa

    allspecs = {n: s for n, s in specs.items() if not s.is_video}  # videos are MP4 files, not columns
    if with_defaults:
        allspecs.update(default_features())
    fields = [arrow_field(s) for s in allspecs.values()]
    return pa.schema(fields, metadata={b"huggingface": json.dumps(hf_features_json(allspecs)).encode()})
