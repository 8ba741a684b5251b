"""LeRobot discovers third-party policies by distribution name (``lerobot_policy_*``) and imports this
module: importing the config registers the ``unidex_dp`` policy type."""

from unidex_policies.dp.configuration_unidex_dp import DPLeRobotConfig  # noqa: F401
from unidex_policies.dp.modeling_unidex_dp import DPLeRobotPolicy  # noqa: F401
