"""LeRobot discovers third-party policies by distribution name (``lerobot_policy_*``) and imports this
module: importing the config registers the ``unidex_pi0`` policy type."""

from unidex_policies.pi0.configuration_unidex_pi0 import Pi0LeRobotConfig  # noqa: F401
from unidex_policies.pi0.modeling_unidex_pi0 import Pi0LeRobotPolicy  # noqa: F401
