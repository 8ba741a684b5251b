"""UniDex core: the FAAS unified action space, specs, plugin registry and kinematics.

Importing this package is cheap and has no side effects: no plugin is loaded and no heavy
library (torch, trimesh) is imported until a function that needs it is called.
"""

from unidex_core._version import __version__
from unidex_core.hookspecs import hookimpl

__all__ = ["__version__", "hookimpl"]
