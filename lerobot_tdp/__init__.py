"""Tube Diffusion Policy (TDP) as a LeRobot plugin: policy type ``tdp``."""

from .configuration_tdp import TDPConfig
from .envs import configs as _env_configs  # noqa: F401  registers --env.type=pusht_disturbed
from .modeling_tdp import TDPPolicy
from .processor_tdp import make_tdp_pre_post_processors

__all__ = ["TDPConfig", "TDPPolicy", "make_tdp_pre_post_processors"]
