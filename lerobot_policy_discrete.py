"""LeRobot discovers plugins by distribution name (`lerobot_policy_*`) and imports that module: this is it."""

import lerobot_discrete_policy  # noqa: F401
