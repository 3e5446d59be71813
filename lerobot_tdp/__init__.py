"""Tube Diffusion Policy (TDP) as a LeRobot plugin: policy type ``tdp``."""

from .configuration_tdp import TDPConfig
from .envs import configs as _env_configs  # noqa: F401  registers --env.type=pusht_disturbed, tactile_grasp
from .envs import register_gym_envs
from .modeling_tdp import TDPPolicy
from .processor_tdp import make_tdp_pre_post_processors

register_gym_envs()  # gymnasium id lerobot_tdp/TactileGrasp-v0

__all__ = ["TDPConfig", "TDPPolicy", "make_tdp_pre_post_processors"]
