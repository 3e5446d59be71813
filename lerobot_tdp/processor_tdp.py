"""Pre/post-processors of TDP, built from LeRobot's own steps plus two of TDP's.

Pre: rename → add batch dim (every vector key, tactile included) → device → signed log (chosen dims) →
normalise (inputs and action). Post: unnormalise → inverse signed log → action deadband (chosen dims) → cpu.

The normaliser is LeRobot's ``NormalizerProcessorStep``; what TDP changes is the statistics it is given
(``tdp_normalization_stats``), saved with the checkpoint (``policy_preprocessor*.safetensors``):

- **Per-channel tactile statistics.** A flat tactile vector is normalised with statistics pooled per channel
  over every pad and taxel (``tactile_layout`` = (pads, channels, rows, cols); one channel when it is
  unknown), as images are normalised per colour channel: a taxel that was never touched in the data shares
  its channel's range instead of having none.
- **Spread floor.** LeRobot replaces a zero range by 1e-8, so an element that never moved in the data (a
  border taxel, a joint at rest) turns a tiny reading at run time into an input of 1e7 or more. Here a zero
  range (MIN_MAX, QUANTILES) or std (MEAN_STD) becomes max(1, |value|) in the element's units, and a non-zero
  one is raised to at least ``normalization_range_floor`` times the element's magnitude. The lower end
  (``min``, ``q01``, ``mean``) is kept, so in-distribution values map as LeRobot maps them.
- **Signed log.** ``signed_log_features`` dims (and the taxels of ``tactile_signed_log_channels``) are mapped
  through ``sign(x) ln(1 + |x| / s)`` before they are normalised, so errors on them are relative (a grip force)
  rather than absolute, and a small part of a wide range (slow slip) is resolved finely.
"""

from __future__ import annotations

from copy import deepcopy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from lerobot.configs import NormalizationMode, PipelineFeatureType, PolicyFeature
from lerobot.configs.types import FeatureType
from lerobot.lerobot_types import TransitionKey
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    NormalizerProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
    RenameObservationsProcessorStep,
    UnnormalizerProcessorStep,
)
from lerobot.processor.factory import make_policy_processor_pipelines
from lerobot.utils.constants import ACTION

from .configuration_tdp import TDPConfig

# Statistics that describe the lower end of an element and the matching spread, per normalisation mode.
_SPREADS = {
    NormalizationMode.MIN_MAX: ("min", "max"),
    NormalizationMode.QUANTILES: ("q01", "q99"),
    NormalizationMode.QUANTILE10: ("q10", "q90"),
}
_ORDER_STATS = ("min", "max", "q01", "q10", "q50", "q90", "q99")


# ---- the signed-log transform --------------------------------------------------------------------------------
def signed_log(x: torch.Tensor | np.ndarray, scale: float):
    """y = sign(x) · ln(1 + |x| / scale): identity-like near 0 (slope 1/scale), logarithmic far from it."""
    if isinstance(x, torch.Tensor):
        return torch.sign(x) * torch.log1p(x.abs() / scale)
    return np.sign(x) * np.log1p(np.abs(x) / scale)


def scale_for_key(key: str, scale: float, scales: dict[str, float]) -> float:
    """The signed-log scale of ``key``: its own in ``scales``, else the shared ``scale``."""
    return scales.get(key, scale)


def signed_exp(y: torch.Tensor | np.ndarray, scale: float):
    """Inverse of ``signed_log``: x = sign(y) · scale · (e^{|y|} − 1)."""
    if isinstance(y, torch.Tensor):
        return torch.sign(y) * scale * torch.expm1(y.abs())
    return np.sign(y) * scale * np.expm1(np.abs(y))


@dataclass
@ProcessorStepRegistry.register(name="tdp_signed_log_processor")
class SignedLogProcessorStep(ProcessorStep):
    """Maps ``dims[key]`` of each named observation or ``action`` through ``signed_log`` (``inverse=True``:
    through ``signed_exp``), at ``scales[key]`` where given and ``scale`` elsewhere. Keys absent from a
    transition are left alone (inference has no action)."""

    dims: dict[str, list[int]] = field(default_factory=dict)
    scale: float = 1.0
    inverse: bool = False
    scales: dict[str, float] = field(default_factory=dict)  # absent from checkpoints made before it: all `scale`

    def __call__(self, transition):
        new = transition.copy()
        fn = signed_exp if self.inverse else signed_log
        observation = new.get(TransitionKey.OBSERVATION)
        if isinstance(observation, dict):
            observation = dict(observation)
            for key, dims in self.dims.items():
                if key != ACTION and key in observation:
                    observation[key] = self._apply(observation[key], dims, fn, self._scale(key))
            new[TransitionKey.OBSERVATION] = observation
        action = new.get(TransitionKey.ACTION)
        if action is not None and ACTION in self.dims:
            new[TransitionKey.ACTION] = self._apply(action, self.dims[ACTION], fn, self._scale(ACTION))
        return new

    def _scale(self, key: str) -> float:
        return scale_for_key(key, self.scale, self.scales)

    @staticmethod
    def _apply(x: torch.Tensor, dims: list[int], fn, scale: float) -> torch.Tensor:
        x = torch.as_tensor(x).clone()
        x[..., dims] = fn(x[..., dims], scale)
        return x

    def get_config(self) -> dict[str, Any]:
        return {
            "dims": {k: list(v) for k, v in self.dims.items()},
            "scale": self.scale,
            "inverse": self.inverse,
            "scales": dict(self.scales),
        }

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@dataclass
@ProcessorStepRegistry.register(name="tdp_action_deadband_processor")
class ActionDeadbandProcessorStep(ProcessorStep):
    """Executes the action's ``dims`` as exactly 0 where ``|a| < threshold`` (the action's own units, after it is
    unnormalised); other values and dimensions pass unchanged. With no dims or a threshold of 0 it is the
    identity, which is what TDP's post-processor holds unless ``action_deadband`` is set."""

    dims: list[int] = field(default_factory=list)
    threshold: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.threshold) and self.threshold >= 0):
            raise ValueError(f"ActionDeadbandProcessorStep: `threshold` must be finite and >= 0, got {self.threshold}.")

    def __call__(self, transition):
        action = transition.get(TransitionKey.ACTION)
        if action is None or not self.dims or self.threshold == 0:
            return transition
        action = torch.as_tensor(action)
        if max(self.dims) >= action.shape[-1]:
            raise ValueError(
                f"ActionDeadbandProcessorStep: `dims` {self.dims} do not fit an action of shape {tuple(action.shape)}."
            )
        new = transition.copy()
        action = action.clone()
        band = action[..., self.dims]  # (..., len(dims))
        action[..., self.dims] = torch.where(band.abs() < self.threshold, torch.zeros_like(band), band)
        new[TransitionKey.ACTION] = action
        return new

    def get_config(self) -> dict[str, Any]:
        return {"dims": list(self.dims), "threshold": self.threshold}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@dataclass
@ProcessorStepRegistry.register(name="tdp_batch_vectors_processor")
class AddBatchDimensionToVectorsStep(ProcessorStep):
    """Adds the batch dimension to 1-D observation vectors LeRobot's batch step does not know (it handles
    ``observation.state`` and ``observation.environment_state`` only), e.g. ``observation.tactile`` from a
    robot frame."""

    keys: list[str] = field(default_factory=list)

    def __call__(self, transition):
        observation = transition.get(TransitionKey.OBSERVATION)
        if not isinstance(observation, dict):
            return transition
        new = transition.copy()
        observation = dict(observation)
        for key in self.keys:
            value = observation.get(key)
            if isinstance(value, torch.Tensor) and value.dim() == 1:
                observation[key] = value.unsqueeze(0)
        new[TransitionKey.OBSERVATION] = observation
        return new

    def get_config(self) -> dict[str, Any]:
        return {"keys": list(self.keys)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


# ---- statistics -------------------------------------------------------------------------------------------
def tdp_normalization_stats(config: TDPConfig, dataset_stats: dict | None) -> dict | None:
    """The statistics TDP's normaliser uses: ``dataset_stats`` (LeRobot's per-element statistics) after the
    signed log of ``signed_log_features``, per-channel pooling of tactile vectors (one channel when the layout
    is unknown), and the spread floor. See the module docstring. Returns numpy arrays; keys without statistics
    are kept as they are."""
    if dataset_stats is None:
        return None
    stats = {
        key: {name: np.asarray(value, dtype=np.float64) for name, value in entry.items()}
        for key, entry in deepcopy(dataset_stats).items()
    }
    features = {**config.input_features, **config.output_features}
    for key, dims in config.signed_log_dims.items():
        if key in stats:
            _signed_log_stats(stats[key], key, dims, config, features)
    for key, ft in config.tactile_features.items():
        if key in stats and len(ft.shape) == 1:
            # Without a layout, the whole vector is one channel: taxels share units more than they differ.
            layout = config.tactile_layout or (1, 1, 1, ft.shape[0])
            stats[key] = pool_per_channel(stats[key], layout)
    for key, ft in features.items():
        mode = config.normalization_mapping.get(ft.type.value, NormalizationMode.IDENTITY)
        if key in stats and ft.type is not FeatureType.VISUAL:
            floor_spread(stats[key], NormalizationMode(mode), config.normalization_range_floor)
    return stats


def _signed_log_stats(entry: dict, key: str, dims: list[int], config: TDPConfig, features: dict) -> None:
    mode = NormalizationMode(config.normalization_mapping.get(features[key].type.value, NormalizationMode.IDENTITY))
    if mode is NormalizationMode.MEAN_STD:
        raise ValueError(
            f"The signed log (`signed_log_features` or `tactile_signed_log_channels`) maps '{key}', which is "
            "normalised with MEAN_STD: mean and std do not carry through a log exactly. Use MIN_MAX or QUANTILES "
            "for its feature type in `normalization_mapping`."
        )
    for name in _ORDER_STATS:  # monotonic: order statistics map exactly
        if name in entry:
            entry[name][dims] = signed_log(
                entry[name][dims], scale_for_key(key, config.signed_log_scale, config.signed_log_key_scales)
            )
    for name in ("mean", "std"):
        entry.pop(name, None)  # not meaningful in log space; MEAN_STD is refused above


def pool_per_channel(entry: dict, layout: tuple[int, int, int, int]) -> dict:
    """Per-element statistics of a flat (pads, channels, rows, cols) vector → the same statistics pooled per
    channel (over pads and taxels), broadcast back to every element. min/max are exact; the pooled mean and
    std are exact for equal counts; quantiles are bounded by the elements' extremes (q_low: min over
    elements, q_high: max), a conservative spread."""
    pads, channels, rows, cols = layout

    def grid(x):
        return np.asarray(x, dtype=np.float64).reshape(pads, channels, rows * cols)

    def broadcast(per_channel):
        return np.broadcast_to(per_channel[None, :, None], (pads, channels, rows * cols)).reshape(-1).copy()

    pooled = {}
    for name, value in entry.items():
        value = np.asarray(value)
        if value.size != pads * channels * rows * cols:
            pooled[name] = value  # e.g. "count"
            continue
        g = grid(value)
        if name in ("min", "q01", "q10"):
            pooled[name] = broadcast(g.min(axis=(0, 2)))
        elif name in ("max", "q90", "q99"):
            pooled[name] = broadcast(g.max(axis=(0, 2)))
        elif name in ("mean", "q50"):
            pooled[name] = broadcast(g.mean(axis=(0, 2)))
    if "mean" in entry and "std" in entry:
        mean, std = grid(entry["mean"]), grid(entry["std"])
        pooled_mean = mean.mean(axis=(0, 2))
        second_moment = (std**2 + mean**2).mean(axis=(0, 2))
        pooled["std"] = broadcast(np.sqrt(np.maximum(second_moment - pooled_mean**2, 0.0)))
    return pooled


def floor_spread(entry: dict, mode: NormalizationMode, fraction: float) -> None:
    """Raise each element's spread (``max − min``, ``q99 − q01``, … or ``std``), keeping its lower end: a spread
    of 0 becomes max(1, |lower end|) (the element never varied: a change of it stays a change of the same size),
    a non-zero one at least ``fraction`` of the element's magnitude max(|low|, |high|) (or |mean|)."""
    if mode is NormalizationMode.MEAN_STD:
        if "std" in entry and "mean" in entry:
            magnitude = np.abs(entry["mean"])
            entry["std"] = _floored(entry["std"], magnitude, fraction)
        return
    if mode not in _SPREADS or not all(k in entry for k in _SPREADS[mode]):
        return
    low_key, high_key = _SPREADS[mode]
    low, high = entry[low_key], entry[high_key]
    entry[high_key] = low + _floored(high - low, np.maximum(np.abs(low), np.abs(high)), fraction)


def _floored(spread: np.ndarray, magnitude: np.ndarray, fraction: float) -> np.ndarray:
    return np.where(spread > 0, np.maximum(spread, fraction * magnitude), np.maximum(1.0, magnitude))


# ---- the pipelines ----------------------------------------------------------------------------------------
def make_tdp_pre_post_processors(
    config: TDPConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    stats = tdp_normalization_stats(config, dataset_stats)
    vector_keys = [k for k, ft in config.input_features.items() if len(ft.shape) == 1]
    pre = [
        RenameObservationsProcessorStep(rename_map={}),
        AddBatchDimensionProcessorStep(),
        AddBatchDimensionToVectorsStep(keys=vector_keys),
        DeviceProcessorStep(device=config.device),
    ]
    post = [
        UnnormalizerProcessorStep(features=config.output_features, norm_map=config.normalization_mapping, stats=stats)
    ]
    signed_log_dims = config.signed_log_dims
    if signed_log_dims:
        scales = {"scale": config.signed_log_scale, "scales": config.signed_log_key_scales}
        pre.append(SignedLogProcessorStep(dims=signed_log_dims, **scales))
        if ACTION in config.signed_log_features:
            post.append(
                SignedLogProcessorStep(dims={ACTION: list(config.signed_log_features[ACTION])}, inverse=True, **scales)
            )
    pre.append(
        NormalizerProcessorStep(
            features={**config.input_features, **config.output_features},
            norm_map=config.normalization_mapping,
            stats=stats,
        )
    )
    # Always present (the identity by default), so a trained checkpoint's deadband is one edit of its json.
    post.append(ActionDeadbandProcessorStep(dims=list(config.action_deadband_dims), threshold=config.action_deadband))
    post.append(DeviceProcessorStep(device="cpu"))
    return make_policy_processor_pipelines(input_steps=pre, output_steps=post)
