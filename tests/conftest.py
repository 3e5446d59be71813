import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import numpy as np
import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_tdp import TDPConfig

SMALL = {"down_dims": (32, 64), "diffusion_step_embed_dim": 16, "tau_embed_dim": 16, "n_groups": 8, "device": "cpu"}

STATE_FEATURES = {
    "observation.state": PolicyFeature(FeatureType.STATE, (2,)),
    "observation.environment_state": PolicyFeature(FeatureType.ENV, (16,)),
}
IMAGE_FEATURES = {
    "observation.state": PolicyFeature(FeatureType.STATE, (2,)),
    "observation.image": PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
}
TACTILE_FEATURES = {
    "observation.state": PolicyFeature(FeatureType.STATE, (4,)),
    "observation.tactile": PolicyFeature(FeatureType.STATE, (48,)),
    "observation.tactile_image": PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
    "observation.images.top": PolicyFeature(FeatureType.VISUAL, (3, 64, 64)),
}
ACTION_FEATURES = {"action": PolicyFeature(FeatureType.ACTION, (2,))}


def small_config(input_features=None, **overrides) -> TDPConfig:
    kwargs = {**SMALL, "crop_shape": (56, 56), **overrides}
    return TDPConfig(
        input_features=dict(input_features or STATE_FEATURES), output_features=dict(ACTION_FEATURES), **kwargs
    )


def random_batch(config: TDPConfig, batch_size=4, seed=0, history=True):
    g = torch.Generator().manual_seed(seed)
    batch = {}
    for key, ft in config.input_features.items():
        lead = (batch_size, config.n_obs_steps) if history else (batch_size,)
        batch[key] = torch.rand(*lead, *ft.shape, generator=g) * 2 - 1
    if history:
        batch["action"] = torch.rand(batch_size, 2, 2, generator=g) * 2 - 1
        batch["action_is_pad"] = torch.zeros(batch_size, 2, dtype=torch.bool)
    return batch


def write_pusht_like_dataset(root, num_episodes=3, episode_length=20, image_shape=None, seed=0):
    """A tiny real LeRobotDataset with Push-T's keys; actions follow a smooth path so losses can drop."""
    from lerobot.datasets import LeRobotDataset

    rng = np.random.default_rng(seed)
    features = {
        "observation.state": {"dtype": "float32", "shape": (2,), "names": None},
        "action": {"dtype": "float32", "shape": (2,), "names": None},
    }
    if image_shape is None:
        features["observation.environment_state"] = {"dtype": "float32", "shape": (16,), "names": None}
    else:
        features["observation.image"] = {
            "dtype": "image",
            "shape": image_shape,
            "names": ["height", "width", "channel"],
        }
    ds = LeRobotDataset.create("local/tiny_pusht", fps=10, features=features, root=root, use_videos=False)
    for _ in range(num_episodes):
        phase = rng.uniform(0, 2 * np.pi)
        for t in range(episode_length):
            angle = phase + 0.2 * t
            action = 256 + 150 * np.array([np.cos(angle), np.sin(angle)], dtype=np.float32)
            frame = {
                "observation.state": action - 5,
                "action": action,
                "task": "Push the T-shaped block onto the target.",
            }
            if image_shape is None:
                frame["observation.environment_state"] = np.tile(action, 8).astype(np.float32) + rng.normal(
                    0, 1, 16
                ).astype(np.float32)
            else:
                frame["observation.image"] = rng.integers(0, 255, image_shape, dtype=np.uint8)
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return ds


@pytest.fixture(scope="session")
def tiny_state_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("data") / "tiny_state"
    write_pusht_like_dataset(root)
    return root


@pytest.fixture(scope="session")
def tiny_image_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("data") / "tiny_image"
    write_pusht_like_dataset(root, image_shape=(96, 96, 3))
    return root
