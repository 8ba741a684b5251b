"""Optional dependencies in one place: what each is for and how to install it."""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from types import ModuleType

from unidex_core.errors import MissingDependencyError

__all__ = ["OPTIONAL", "Optional", "is_available", "require"]


@dataclass(frozen=True)
class Optional:
    """An optional dependency: its import name, distribution, extra of unidex-core and purpose.

    ``extra`` is ``None`` for a package that cannot share unidex-core's environment; ``install``
    then says how to get it.
    """

    module: str
    package: str
    extra: str | None
    purpose: str
    install: str | None = None

    @property
    def install_command(self) -> str:
        if self.install is not None:
            return self.install
        return f"pip install 'unidex-core[{self.extra}]'"


OPTIONAL: dict[str, Optional] = {
    o.module: o
    for o in (
        Optional("torch", "torch", "kinematics", "batched kinematics and retargeting"),
        Optional("pytorch_kinematics", "pytorch-kinematics", "kinematics", "batched forward kinematics"),
        Optional("yourdfpy", "yourdfpy", "kinematics", "URDF models and meshes"),
        Optional("trimesh", "trimesh", "kinematics", "hand meshes and point samples"),
        Optional("matplotlib", "matplotlib", "viz", "hand pictures and reports"),
        Optional("pyarrow", "pyarrow", "dataset", "LeRobot dataset writing"),
        Optional("fpsample", "fpsample", "pointcloud", "fast farthest-point sampling of point clouds"),
        Optional("open3d", "open3d-cpu", "open3d", "an alternative FPS backend (not needed: fpsample is faster)"),
        Optional("viser", "viser", "gui", "the calibration web GUI"),
        Optional("ray", "ray", "ray", "the Ray executor"),
        Optional("av", "av", "video", "video features (unidex convert --images)"),
        Optional("lerobot", "lerobot", "lerobot", "training policies inside LeRobot (Python >= 3.12)"),
        Optional("accelerate", "accelerate", "lerobot", "multi-process training (unidex train)"),
    )
}


def is_available(module: str) -> bool:
    """True if ``module`` can be imported (without importing it)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(module: str, purpose: str | None = None) -> ModuleType:
    """Import an optional module or raise :class:`MissingDependencyError` with the install command."""
    opt = OPTIONAL.get(module, Optional(module, module, "all", module))
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise MissingDependencyError(opt.package, opt.extra, purpose or opt.purpose,
                                     install=opt.install) from err
