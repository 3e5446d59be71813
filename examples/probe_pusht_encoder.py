"""Does an image Push-T policy's camera encoder see the T? A linear probe from its features to the block.

    python examples/probe_pusht_encoder.py --checkpoint CKPT [--checkpoint CKPT ...] [--seeds 50000 50040]
        [--untrained_draws 5]

The expert's episodes on unseen seeds give frames whose block pose is known: the same seed's state episode gives
the block's 8 keypoints tick by tick (the expert and the physics are deterministic, which the script checks on the
agent's positions). Each checkpoint's camera encoder, in eval mode (centre crop), encodes every frame normalised by
the checkpoint's own pre-processor: what its denoiser and field are conditioned on. A ridge regression fitted on
the first 70 % of the episodes predicts the keypoints of the others; printed per checkpoint, beside the same
encoder untrained (freshly initialised from the same config): the held-out R² of the block's keypoints (1: the
features place the block exactly; 0: no better than its mean position) and of the agent's position.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from lerobot_tdp.benchmarks import ridge_r2
from lerobot_tdp.dagger import PolicyDriver
from lerobot_tdp.envs.pusht import PushTTask

IMAGE_KEY = "observation.image"
TRAIN_SHARE = 0.7


def expert_frames(seeds: range) -> dict[str, np.ndarray]:
    """Frames of the expert's episodes: images (N, 96, 96, 3), agent xy (N, 2), block keypoints (N, 16), episode
    index (N,)."""
    task = PushTTask()
    images, agents, blocks, episode = [], [], [], []
    for i, seed in enumerate(seeds):
        seen = task.run_expert_episode("image", seed).frames
        state = task.run_expert_episode("state", seed).frames
        seen_agent = np.stack([f["observation.state"] for f in seen])
        state_agent = np.stack([f["observation.state"] for f in state])
        if seen_agent.shape != state_agent.shape or not np.allclose(seen_agent, state_agent, atol=1e-4):
            raise RuntimeError(f"seed {seed}: the image and state episodes differ; the block pose is unknown")
        images += [f[IMAGE_KEY] for f in seen]
        agents.append(seen_agent)
        blocks += [f["observation.environment_state"] for f in state]
        episode += [i] * len(seen)
    return {
        "images": np.stack(images),
        "agent": np.concatenate(agents),
        "block": np.stack(blocks),
        "episode": np.array(episode),
    }


def camera_encoder(policy) -> torch.nn.Module:
    """The module that turns one camera frame into the features the policy is conditioned on."""
    if policy.config.type == "tdp":
        return policy.model.encoder.image_encoder(IMAGE_KEY)
    if policy.config.type == "diffusion":  # one encoder per camera (a ModuleList) or one shared
        encoder = policy.diffusion.rgb_encoder
        return encoder[0] if isinstance(encoder, torch.nn.ModuleList) else encoder
    raise ValueError(f"no camera encoder known for policy type {policy.config.type!r}")


def encode(policy, preprocessor, images: np.ndarray, batch_size: int = 64) -> np.ndarray:
    encoder = camera_encoder(policy).eval()
    features = []
    for start in range(0, len(images), batch_size):
        chunk = torch.from_numpy(images[start : start + batch_size]).permute(0, 3, 1, 2).float() / 255  # (B, 3, H, W)
        normalised = preprocessor({IMAGE_KEY: chunk, "observation.state": torch.zeros(len(chunk), 2)})[IMAGE_KEY]
        with torch.inference_mode():
            features.append(encoder(normalised).numpy())
    return np.concatenate(features)


def probe(checkpoint: Path, frames: dict[str, np.ndarray], untrained_draws: int = 1) -> dict:
    """The trained encoder's R²s, and the untrained one's (the mean of ``untrained_draws`` initialisations, each
    draw's under ``untrained_draws_r2`` when there are several: how far one draw's floor can be trusted)."""
    torch.manual_seed(0)  # before the trained policy is built: the first untrained draw follows it
    driver = PolicyDriver(checkpoint)  # the checkpoint as lerobot-eval loads it, with its processors
    if IMAGE_KEY not in driver.image_keys:
        raise ValueError(f"{checkpoint} reads no {IMAGE_KEY} (its inputs: {driver.input_keys})")
    train = frames["episode"] < np.quantile(np.unique(frames["episode"]), TRAIN_SHARE)

    def r2s(policy) -> dict[str, float]:
        features = encode(policy, driver.preprocessor, frames["images"])
        return {
            "block_r2": ridge_r2(features, frames["block"], train),
            "agent_r2": ridge_r2(features, frames["agent"], train),
        }

    result = {"trained": r2s(driver.policy)}
    draws = []
    for draw in range(untrained_draws):
        if draw:
            torch.manual_seed(draw)
        draws.append(r2s(type(driver.policy)(driver.policy.config)))
    result["untrained"] = {key: float(np.mean([d[key] for d in draws])) for key in draws[0]}
    if untrained_draws > 1:
        result["untrained_draws_r2"] = draws
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", type=Path, action="append", required=True)
    parser.add_argument("--seeds", type=int, nargs=2, default=(50000, 50040), metavar=("FIRST", "END"))
    parser.add_argument("--untrained_draws", type=int, default=1, help="initialisations of the untrained encoder")
    args = parser.parse_args()
    if args.untrained_draws < 1:
        parser.error(f"--untrained_draws must be at least 1, got {args.untrained_draws}")
    frames = expert_frames(range(*args.seeds))
    report = {"frames": len(frames["images"]), "episodes": args.seeds[1] - args.seeds[0]}
    print(json.dumps(report), flush=True)
    for checkpoint in args.checkpoint:
        print(json.dumps({str(checkpoint): probe(checkpoint, frames, args.untrained_draws)}), flush=True)


if __name__ == "__main__":
    main()
