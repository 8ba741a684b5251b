"""LeRobot discovers third-party policies by distribution name (``lerobot_policy_*``) and imports this
module: importing the config registers the ``unidex_dp3`` policy type."""

from unidex_policies.dp3.configuration_unidex_dp3 import DP3LeRobotConfig  # noqa: F401
from unidex_policies.dp3.modeling_unidex_dp3 import DP3LeRobotPolicy  # noqa: F401
