"""Discrete Policy (Wu, Zhu et al., ICRA 2025) as a LeRobot policy plugin: `--policy.type=discrete`."""

import os
import sys

# The plugin's envs render offscreen (rendering.CameraRig). MuJoCo picks its OpenGL backend once, when it is
# imported, from MUJOCO_GL, and its default (GLFW) needs a display: on a headless Linux machine `lerobot-eval
# --env.type=metaworld_cameras` would die in mjr_makeContext. LeRobot imports plugins before anything imports
# mujoco, so default to EGL here; a MUJOCO_GL the user set wins.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from .aloha_env import AlohaCamerasEnvConfig  # noqa: E402
from .configuration_discrete import DiscreteConfig  # noqa: E402
from .kitchen_env import FrankaKitchenEnvConfig  # noqa: E402
from .metaworld_env import MetaworldCamerasEnvConfig  # noqa: E402
from .modeling_discrete import DiscretePolicy  # noqa: E402
from .processor_discrete import make_discrete_pre_post_processors  # noqa: E402
from .schedulers import DiscreteTwoStageSchedulerConfig  # noqa: E402

__all__ = [
    "AlohaCamerasEnvConfig",
    "DiscreteConfig",
    "DiscretePolicy",
    "DiscreteTwoStageSchedulerConfig",
    "FrankaKitchenEnvConfig",
    "MetaworldCamerasEnvConfig",
    "make_discrete_pre_post_processors",
]
