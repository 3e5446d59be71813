"""Observation encoders: vectors pass through, RGB cameras and tactile images get a ResNet each,
tactile vectors an MLP each. Their features are concatenated per observation step and flattened
over the observation history into the FiLM conditioning vector."""

from __future__ import annotations

import torch
import torchvision
from lerobot.policies.diffusion.modeling_diffusion import SpatialSoftmax
from torch import Tensor, nn

from ..configuration_tdp import TDPConfig


def _group_norm_like(bn: nn.BatchNorm2d) -> nn.GroupNorm:
    return nn.GroupNorm(num_groups=max(bn.num_features // 16, 1), num_channels=bn.num_features)


def _replace_batch_norm(module: nn.Module) -> nn.Module:
    for name, child in module.named_children():
        if isinstance(child, nn.BatchNorm2d):
            setattr(module, name, _group_norm_like(child))
        else:
            _replace_batch_norm(child)
    return module


class ResNetImageEncoder(nn.Module):
    """(B, C, H, W) image in [0, 1] (or normalised) → (B, 2·num_keypoints) spatial-softmax keypoint features."""

    def __init__(
        self,
        image_shape: tuple[int, int, int],
        backbone: str = "resnet18",
        pretrained_weights: str | None = None,
        use_group_norm: bool = True,
        crop_shape: tuple[int, int] | None = None,
        crop_is_random: bool = True,
        num_keypoints: int = 32,
    ):
        super().__init__()
        channels = image_shape[0]
        self.center_crop = torchvision.transforms.CenterCrop(crop_shape) if crop_shape else None
        self.random_crop = torchvision.transforms.RandomCrop(crop_shape) if crop_shape and crop_is_random else None
        resnet = getattr(torchvision.models, backbone)(weights=pretrained_weights)
        if channels != 3:
            resnet.conv1 = nn.Conv2d(channels, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.backbone = nn.Sequential(*list(resnet.children())[:-2])  # drop avgpool and fc
        if use_group_norm:
            _replace_batch_norm(self.backbone)
        height_width = tuple(crop_shape) if crop_shape else tuple(image_shape[1:])
        with torch.no_grad():
            feature_shape = self.backbone(torch.zeros(1, channels, *height_width)).shape[1:]
        self.pool = SpatialSoftmax(feature_shape, num_kp=num_keypoints)
        self.feature_dim = 2 * num_keypoints
        self.out = nn.Sequential(nn.Linear(self.feature_dim, self.feature_dim), nn.ReLU())

    def forward(self, images: Tensor) -> Tensor:
        if self.center_crop is not None:
            images = self.random_crop(images) if self.training and self.random_crop else self.center_crop(images)
        keypoints = self.pool(self.backbone(images))  # (B, K, 2)
        return self.out(keypoints.flatten(start_dim=1))  # (B, 2K)


class TactileVectorEncoder(nn.Module):
    """(B, D_tactile) dense tactile vector → (B, feature_dim)."""

    def __init__(self, input_dim: int, hidden_dim: int, feature_dim: int):
        super().__init__()
        self.feature_dim = feature_dim
        self.net = nn.Sequential(
            nn.Linear(input_dim, hidden_dim), nn.Mish(), nn.Linear(hidden_dim, feature_dim), nn.Mish()
        )

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


def _module_key(feature_key: str) -> str:
    return feature_key.replace(".", "__")  # ModuleDict keys may not contain dots


class ObservationEncoder(nn.Module):
    """Encodes a batch of observation histories {key: (B, n_obs_steps, ...)} into (B, cond_dim)."""

    def __init__(self, config: TDPConfig):
        super().__init__()
        self.n_obs_steps = config.n_obs_steps
        self.vector_keys = list(config.vector_features)
        self.image_keys = list(config.camera_features)
        tactile = config.tactile_features
        self.tactile_image_keys = [k for k, ft in tactile.items() if len(ft.shape) == 3]
        self.tactile_vector_keys = [k for k, ft in tactile.items() if len(ft.shape) == 1]

        def resnet(shape, crop):
            return ResNetImageEncoder(
                tuple(shape), config.vision_backbone, config.pretrained_backbone_weights, config.use_group_norm,
                crop, config.crop_is_random, config.spatial_softmax_num_keypoints,
            )

        # Cameras are cropped; tactile images are not (a crop would cut taxels off).
        self.image_encoders = nn.ModuleDict(
            {_module_key(k): resnet(config.input_features[k].shape, config.crop_shape) for k in self.image_keys}
            | {_module_key(k): resnet(config.input_features[k].shape, None) for k in self.tactile_image_keys}
        )
        self.tactile_encoders = nn.ModuleDict(
            {
                _module_key(k): TactileVectorEncoder(
                    config.input_features[k].shape[0], config.tactile_mlp_hidden_dim, config.tactile_feature_dim
                )
                for k in self.tactile_vector_keys
            }
        )
        per_step = sum(config.input_features[k].shape[0] for k in self.vector_keys)
        per_step += sum(enc.feature_dim for enc in self.image_encoders.values())
        per_step += sum(enc.feature_dim for enc in self.tactile_encoders.values())
        self.feature_dim_per_step = per_step
        self.cond_dim = per_step * config.n_obs_steps

    @property
    def input_keys(self) -> list[str]:
        return self.vector_keys + self.image_keys + self.tactile_image_keys + self.tactile_vector_keys

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        return self.encode_steps(batch).flatten(start_dim=1)  # (B, S·per_step)

    def encode_steps(self, batch: dict[str, Tensor]) -> Tensor:
        """{key: (B, S, ...)} → per-step features (B, S, per_step). Steps are encoded independently, so a
        rollout can encode each new observation once and keep the features of the earlier ones."""
        feats = [batch[k] for k in self.vector_keys]  # each (B, S, D)
        for k in self.image_keys + self.tactile_image_keys:
            images = batch[k]  # (B, S, C, H, W)
            encoded = self.image_encoders[_module_key(k)](images.flatten(0, 1))  # (B·S, F)
            feats.append(encoded.unflatten(0, images.shape[:2]))  # (B, S, F)
        for k in self.tactile_vector_keys:
            feats.append(self.tactile_encoders[_module_key(k)](batch[k]))  # (B, S, F)
        return torch.cat(feats, dim=-1)  # (B, S, per_step)
