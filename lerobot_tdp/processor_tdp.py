"""Pre/post-processors of TDP, built from LeRobot's own steps.

Pre: rename → add batch dim → device → normalise (inputs and action). Post: unnormalise → cpu.
The normaliser's statistics are saved with the checkpoint (policy_preprocessor*.safetensors).
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from .configuration_tdp import TDPConfig


def make_tdp_pre_post_processors(
    config: TDPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    return make_default_pre_post_processors(config, dataset_stats)
