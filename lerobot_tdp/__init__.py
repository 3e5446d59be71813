"""Tube Diffusion Policy (TDP) as a LeRobot plugin: policy type ``tdp``."""

from .configuration_tdp import TDPConfig
from .dataset_compat import install_column_queries
from .envs import configs as _env_configs  # noqa: F401  registers --env.type=pusht_disturbed, tactile_grasp
from .envs import register_gym_envs
from .modeling_tdp import TDPPolicy
from .processor_tdp import make_tdp_pre_post_processors

register_gym_envs()  # gymnasium id lerobot_tdp/TactileGrasp-v0
install_column_queries()  # LeRobot 0.6.x: delta windows read only their own column (dataset_compat.py)

__all__ = ["TDPConfig", "TDPPolicy", "make_tdp_pre_post_processors"]
