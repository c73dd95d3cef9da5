"""Discrete Policy (Wu, Zhu et al., ICRA 2025) as a LeRobot policy plugin: `--policy.type=discrete`."""

from .aloha_env import AlohaCamerasEnvConfig
from .configuration_discrete import DiscreteConfig
from .kitchen_env import FrankaKitchenEnvConfig
from .metaworld_env import MetaworldCamerasEnvConfig
from .modeling_discrete import DiscretePolicy
from .processor_discrete import make_discrete_pre_post_processors
from .schedulers import DiscreteTwoStageSchedulerConfig

__all__ = [
    "AlohaCamerasEnvConfig",
    "DiscreteConfig",
    "DiscretePolicy",
    "DiscreteTwoStageSchedulerConfig",
    "FrankaKitchenEnvConfig",
    "MetaworldCamerasEnvConfig",
    "make_discrete_pre_post_processors",
]
