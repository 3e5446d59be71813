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
    """(B, C, H, W) image in [0, 1] (or normalised) → (B, 2·num_keypoints) spatial-softmax keypoint features.

    The same recipe as LeRobot's ``DiffusionRgbEncoder`` (ResNet trunk, GroupNorm for BatchNorm, spatial softmax,
    linear + ReLU), which it reuses ``SpatialSoftmax`` from. It is not that class because that one is built from a
    whole DiffusionConfig and shapes every camera after the first image feature: here each encoder gets its own
    input shape, any channel count (tactile images) and its own crop (tactile images are not cropped). The
    BatchNorm swap is four lines rather than LeRobot's private ``_replace_submodules``.
    """

    def __init__(
        self,
        image_shape: tuple[int, int, int],
        backbone: str = "resnet18",
        pretrained_weights: str | None = None,
        use_group_norm: bool = True,
        crop_shape: tuple[int, int] | None = None,
        crop_is_random: bool = True,
        num_keypoints: int = 32,
        channels_last: bool = False,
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
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format

    def train(self, mode: bool = True) -> ResNetImageEncoder:
        """The backbone's weights go channels-last only to act (eval mode). Optimizer state takes the weights'
        format, and LeRobot saves it with safetensors, which refuses channels-last Adam moments; while training,
        the channels-last input still runs the convolutions channels-last (their output follows the input)."""
        super().train(mode)
        if self.memory_format is torch.channels_last:  # contiguous backbones never change format
            self.backbone.to(memory_format=torch.contiguous_format if mode else torch.channels_last)
        return self

    def forward(self, images: Tensor) -> Tensor:
        if self.center_crop is not None:
            images = self.random_crop(images) if self.training and self.random_crop else self.center_crop(images)
        keypoints = self.pool(self.backbone(images.contiguous(memory_format=self.memory_format)))  # (B, K, 2)
        return self.out(keypoints.flatten(start_dim=1))  # (B, 2K)


class TactileVectorEncoder(nn.Module):
    """The paper's tactile encoder: (..., D_tactile) dense tactile vector → MLP → (..., feature_dim)."""

    def __init__(self, input_dim: int, hidden_dim: int, feature_dim: int):
        super().__init__()
        self.feature_dim = feature_dim
        self.net = nn.Sequential(
            nn.Linear(input_dim, hidden_dim), nn.Mish(), nn.Linear(hidden_dim, feature_dim), nn.Mish()
        )

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class TactileGridEncoder(nn.Module):
    """A small CNN per pad over its taxel grid, no weight sharing between pads.

    (..., pads·channels·rows·cols) flat vector → per pad (channels, rows, cols) → 3 convolutions (the last two
    strided) → global average and max pooling (a contact patch's mean slip and its peak) → linear →
    (..., feature_dim), each pad contributing feature_dim // pads.
    """

    def __init__(self, layout: tuple[int, int, int, int], feature_dim: int, width: int = 32):
        super().__init__()
        self.layout = tuple(layout)
        pads, channels = layout[0], layout[1]
        per_pad = max(feature_dim // pads, 1)
        self.feature_dim = per_pad * pads

        def pad_net() -> nn.Sequential:
            return nn.Sequential(
                nn.Conv2d(channels, width // 2, 3, padding=1),
                nn.Mish(),
                nn.Conv2d(width // 2, width, 3, stride=2, padding=1),
                nn.Mish(),
                nn.Conv2d(width, width, 3, stride=2, padding=1),
                nn.Mish(),
            )

        self.pads = nn.ModuleList([pad_net() for _ in range(pads)])
        self.heads = nn.ModuleList([nn.Sequential(nn.Linear(2 * width, per_pad), nn.Mish()) for _ in range(pads)])

    def forward(self, x: Tensor) -> Tensor:
        lead = x.shape[:-1]
        grids = x.reshape(-1, *self.layout)  # (N, pads, C, H, W)
        features = []
        for i, (net, head) in enumerate(zip(self.pads, self.heads, strict=True)):
            h = net(grids[:, i])  # (N, width, H/4, W/4)
            pooled = torch.cat([h.mean(dim=(-2, -1)), h.amax(dim=(-2, -1))], dim=-1)  # (N, 2·width)
            features.append(head(pooled))  # (N, per_pad)
        return torch.cat(features, dim=-1).reshape(*lead, self.feature_dim)  # (..., feature_dim)


class TactilePCAEncoder(nn.Module):
    """A PCA embedding of the (normalised) tactile vector, as Reactive Diffusion Policy embeds its tactile
    signals, followed by an MLP. The basis is fitted once on training data (``fit``) and stored with the
    checkpoint as buffers; coefficients are divided by their training std so they are O(1).

        z = ((x − μ) Wᵀ) / s,   W: (K, D) top principal directions,  s: (K,) their std
    """

    def __init__(self, input_dim: int, num_components: int, hidden_dim: int, feature_dim: int):
        super().__init__()
        self.feature_dim = feature_dim
        self.register_buffer("mean", torch.zeros(input_dim))
        self.register_buffer("components", torch.zeros(num_components, input_dim))
        self.register_buffer("scale", torch.ones(num_components))
        self.register_buffer("fitted", torch.zeros(()))  # 1.0 once fitted (float: the EMA averages buffers)
        self.mlp = nn.Sequential(
            nn.Linear(num_components, hidden_dim), nn.Mish(), nn.Linear(hidden_dim, feature_dim), nn.Mish()
        )

    @torch.no_grad()
    def fit(self, samples: Tensor) -> Tensor:
        """Fit the basis on (N, D) normalised samples; returns the explained-variance ratio of each component."""
        num_components, input_dim = self.components.shape
        if samples.ndim != 2 or samples.shape[1] != input_dim:
            raise ValueError(f"PCA samples must be (N, {input_dim}), got {tuple(samples.shape)}.")
        samples = samples.to(torch.float64)
        mean = samples.mean(dim=0)  # (D,)
        _, singular, vh = torch.linalg.svd(samples - mean, full_matrices=False)  # vh: (min(N, D), D)
        k = min(num_components, vh.shape[0])
        std = singular[:k] / max(samples.shape[0] - 1, 1) ** 0.5  # (k,)
        self.mean.copy_(mean)
        self.components.zero_()
        self.components[:k] = vh[:k]
        self.scale.fill_(1.0)
        self.scale[:k] = std.clamp_min(1e-6)
        self.fitted.fill_(1.0)
        return (singular[:k] ** 2) / (singular**2).sum().clamp_min(1e-12)

    def forward(self, x: Tensor) -> Tensor:
        if self.training and not self.fitted:  # a loaded checkpoint holds the fitted basis
            raise RuntimeError(
                "The PCA tactile encoder has not been fitted: build the policy with dataset metadata (lerobot-train "
                "does) or call TDPPolicy.fit_tactile_pca(...) before training."
            )
        z = (x - self.mean) @ self.components.T / self.scale  # (..., K)
        return self.mlp(z)


def tactile_vector_encoder(config: TDPConfig, input_dim: int) -> nn.Module:
    """The encoder ``config.tactile_encoder`` names, for one flat tactile vector of ``input_dim`` values."""
    if config.tactile_encoder == "conv":
        return TactileGridEncoder(config.tactile_layout, config.tactile_feature_dim)
    if config.tactile_encoder == "pca":
        return TactilePCAEncoder(
            input_dim, config.tactile_pca_components, config.tactile_mlp_hidden_dim, config.tactile_feature_dim
        )
    return TactileVectorEncoder(input_dim, config.tactile_mlp_hidden_dim, config.tactile_feature_dim)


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
                tuple(shape),
                config.vision_backbone,
                config.pretrained_backbone_weights,
                config.use_group_norm,
                crop,
                config.crop_is_random,
                config.spatial_softmax_num_keypoints,
                config.channels_last,
            )

        # Cameras are cropped; tactile images are not (a crop would cut taxels off).
        self.image_encoders = nn.ModuleDict(
            {_module_key(k): resnet(config.input_features[k].shape, config.crop_shape) for k in self.image_keys}
            | {_module_key(k): resnet(config.input_features[k].shape, None) for k in self.tactile_image_keys}
        )
        self.tactile_encoders = nn.ModuleDict(
            {
                _module_key(k): tactile_vector_encoder(config, config.input_features[k].shape[0])
                for k in self.tactile_vector_keys
            }
        )
        vector_dim = sum(config.input_features[k].shape[0] for k in self.vector_keys)
        image_dim = sum(enc.feature_dim for enc in self.image_encoders.values())
        tactile_vector_dim = sum(enc.feature_dim for enc in self.tactile_encoders.values())
        per_step = vector_dim + image_dim + tactile_vector_dim
        # The earliest `image_blind_steps` steps give their vector columns only (config.n_image_obs_steps).
        self.image_blind_steps = config.n_obs_steps - config.image_obs_steps if image_dim else 0
        self.image_columns = (vector_dim, vector_dim + image_dim)  # per-step features: vectors, images, tactile
        self.cond_dim = per_step * config.n_obs_steps - image_dim * self.image_blind_steps

    @property
    def pca_keys(self) -> list[str]:
        """Tactile keys whose encoder is a PCA embedding that must be fitted on training data."""
        return [k for k in self.tactile_vector_keys if isinstance(self.tactile_encoder(k), TactilePCAEncoder)]

    def tactile_encoder(self, key: str) -> nn.Module:
        return self.tactile_encoders[_module_key(key)]

    def image_encoder(self, key: str) -> ResNetImageEncoder:
        return self.image_encoders[_module_key(key)]

    @property
    def input_keys(self) -> list[str]:
        return self.vector_keys + self.image_keys + self.tactile_image_keys + self.tactile_vector_keys

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """{key: (B, n_obs_steps, ...)} → conditioning (B, cond_dim). The image-blind steps' images are not
        encoded."""
        blind = self.image_blind_steps
        if blind == 0:
            return self.encode_steps(batch).flatten(start_dim=1)  # (B, S·per_step)
        earlier = self.encode_steps({k: batch[k][:, :blind] for k in self.input_keys}, with_images=False)
        latest = self.encode_steps({k: batch[k][:, blind:] for k in self.input_keys})  # (B, S - S_b, per_step)
        return _join_steps(earlier, latest)  # (B, cond_dim)

    def condition(self, steps: Tensor) -> Tensor:
        """Per-step features (B, n_obs_steps, per_step) of ``encode_steps`` → the conditioning (B, cond_dim) that
        ``forward`` gives for the same observations: the image-blind steps keep their vector columns only."""
        blind = self.image_blind_steps
        if blind == 0:
            return steps.flatten(start_dim=1)  # (B, S·per_step)
        start, end = self.image_columns
        earlier = torch.cat([steps[:, :blind, :start], steps[:, :blind, end:]], dim=-1)  # (B, S_b, V)
        return _join_steps(earlier, steps[:, blind:])  # (B, cond_dim)

    def encode_steps(self, batch: dict[str, Tensor], with_images: bool = True) -> Tensor:
        """{key: (B, S, ...)} → per-step features (B, S, per_step), or without images their vector columns
        (B, S, V). Steps are encoded independently, so a rollout can encode each new observation once and keep
        the features of the earlier ones."""
        feats = [batch[k] for k in self.vector_keys]  # each (B, S, D)
        for k in self.image_keys + self.tactile_image_keys if with_images else []:
            images = batch[k]  # (B, S, C, H, W)
            encoded = self.image_encoders[_module_key(k)](images.flatten(0, 1))  # (B·S, F)
            feats.append(encoded.unflatten(0, images.shape[:2]))  # (B, S, F)
        for k in self.tactile_vector_keys:
            feats.append(self.tactile_encoders[_module_key(k)](batch[k]))  # (B, S, F)
        return torch.cat(feats, dim=-1)  # (B, S, per_step)


def _join_steps(earlier: Tensor, latest: Tensor) -> Tensor:
    """The conditioning from the image-blind steps' vector features (B, S_b, V) and the latest steps' full
    features (B, S − S_b, per_step): (B, S_b·V + (S − S_b)·per_step)."""
    return torch.cat([earlier.flatten(start_dim=1), latest.flatten(start_dim=1)], dim=1)
