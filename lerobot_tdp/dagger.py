"""A trained policy driving demonstration episodes while the expert labels them (DAgger, Ross et al. 2011).

Behaviour cloning learns the expert's action on the states the expert visits; a learned policy's small errors
lead it into states no demonstration shows, and there it has no data. ``lerobot-tdp-collect
--dagger_policy_path=...`` runs episodes in which the policy's action is executed while the expert's action for
the state reached is recorded as the label, so the aggregated dataset covers the states the policy drifts into.

``PolicyDriver`` is that executor: a checkpoint loaded as ``lerobot-eval`` loads it (its config, pre- and
post-processors, CLI-style overrides), fed the dataset-key frame of each observation. Seeded per episode, so a
collection is reproducible.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np

# Which labelling rules a DAgger collection used, recorded in meta/collection.json: 1, the expert follows the
# command the policy reached; 2, and leaves a re-grasp once the box is off the table (README, tactile step 26);
# 3, and holds a squeeze the policy raised past the touch force while closing instead of lowering it (step 29).
LABELS_VERSION = 3


def weights_sha256(policy_path: Path) -> str:
    """SHA-256 of the checkpoint's ``model.safetensors``: which weights drove a collection."""
    weights = Path(policy_path) / "model.safetensors"
    if not weights.is_file():
        raise FileNotFoundError(f"--dagger_policy_path={policy_path} holds no model.safetensors (a checkpoint's "
                                "pretrained_model folder is expected).")  # fmt: skip
    digest = hashlib.sha256()
    with weights.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class PolicyDriver:
    """``driver(frame) → action`` (float32, the env's action) for one episode after ``reset(seed)``; ``frame``
    holds the observation in dataset keys (vectors as float arrays, images as HWC uint8)."""

    def __init__(self, policy_path: Path, overrides: tuple[str, ...] = ()):
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        import lerobot_tdp  # noqa: F401  (registers the tdp policy type)

        torch.set_num_threads(1)  # one per collection worker
        # lerobot-eval's "--policy.<field>=..." form, as the config itself parses it: "--<field>=..."
        fields = [f"--{o.removeprefix('--policy.')}" if o.startswith("--policy.") else o for o in overrides]
        config = PreTrainedConfig.from_pretrained(policy_path, cli_overrides=fields)
        config.device = "cpu"
        self.policy = get_policy_class(config.type).from_pretrained(policy_path, config=config).eval()
        self.preprocessor, self.postprocessor = make_pre_post_processors(config, pretrained_path=str(policy_path))
        self.input_keys = list(config.input_features)
        self.image_keys = set(config.image_features)  # observation.image, observation.images.<camera>

    def reset(self, seed: int) -> None:
        import torch

        torch.manual_seed(seed)
        self.policy.reset()

    def __call__(self, frame: dict[str, np.ndarray]) -> np.ndarray:
        import torch

        missing = [k for k in self.input_keys if k not in frame]
        if missing:
            raise KeyError(f"the policy reads {missing}, which the task's observation does not give "
                           f"(it gives {sorted(frame)}).")  # fmt: skip
        batch = {}
        for key in self.input_keys:
            value = torch.from_numpy(np.asarray(frame[key]))
            if key in self.image_keys:  # HWC uint8 → CHW float in [0, 1], as LeRobot's env conversion does
                value = value.permute(2, 0, 1).float() / 255.0
            batch[key] = value[None]
        with torch.inference_mode():
            action = self.postprocessor(self.policy.select_action(self.preprocessor(batch)))
        return action.numpy()[0].astype(np.float32)


@functools.cache
def policy_driver(policy_path: str, overrides: tuple[str, ...] = ()) -> PolicyDriver:
    """One driver per collection worker process and checkpoint (loading it per episode would dominate)."""
    return PolicyDriver(Path(policy_path), overrides)
