"""LeRobot discovers the plugin by distribution name; a failure there is only logged, so test it explicitly."""

import importlib.metadata
import subprocess
import sys


def test_distribution_name_is_discoverable():
    dist = importlib.metadata.distribution("lerobot_policy_discrete")
    assert dist.metadata["Name"] == "lerobot_policy_discrete"  # underscores: LeRobot skips hyphenated names


def test_lerobot_discovery_registers_the_policy_in_a_fresh_process():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "from lerobot.configs.policies import PreTrainedConfig\n"
        "from lerobot.policies.factory import get_policy_class, make_pre_post_processors\n"
        "from lerobot.optim.schedulers import LRSchedulerConfig\n"
        "print(PreTrainedConfig.get_choice_class('discrete').__name__, get_policy_class('discrete').__name__,"
        " LRSchedulerConfig.get_choice_class('discrete_two_stage').__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["DiscreteConfig", "DiscretePolicy", "DiscreteTwoStageSchedulerConfig"]
