"""LeRobot discovers third-party policies by distribution name (``lerobot_policy_*``) and imports this
module: importing the config registers the ``unidex_vla`` policy type."""

from unidex_policies.unidex_vla.configuration_unidex_vla import UniDexVLALeRobotConfig  # noqa: F401
from unidex_policies.unidex_vla.modeling_unidex_vla import UniDexVLALeRobotPolicy  # noqa: F401
