"""Has a Push-T TDP checkpoint's streaming field learned to carry the action along? Its velocity on the expert's
own unseen episodes.

    python examples/probe_pusht_field.py --checkpoint CKPT [--checkpoint CKPT ...] [--seeds 50000 50020]
        [--obs_type image]

Each demonstration step a[s−1] → a[s], with the observation history ending at s (``n_obs_steps`` frames, the
episode's first repeated before it; what the stream loss trains on), is put to the checkpoint's EMA field at every
chunk tick j = 1 … H_e, τ = (j−1)Δτ, with the action on the nominal trajectory, a = ξ(τ) = a[s−1]. There the target
is the feed-forward alone, v* = ξ' = (a[s] − a[s−1]) / Δτ, and the field's v̂ = v_θ(ξ, τ | o_s) is compared with it
(all in normalised action units):

- ``feedforward_r2``: 1 − Σ‖v̂ − ξ'‖² / Σ‖ξ' − mean ξ'‖² (1: the field predicts the demonstration's next move; 0: no
  better than the mean move);
- ``feedforward_gain``: the slope Σ v̂·ξ' / Σ ξ'·ξ' (1: full speed along the demonstration; below 1: the field moves
  the action in the right direction but too little, as a regression that averages several possible moves does);
- ``move_px`` / ``demo_move_px``: the field's and the demonstration's move per tick, Δτ·‖v‖, in pixels;
- ``contraction_k``: −(v̂(ξ + δu) − v̂(ξ))·u / δ for random unit u and δ = σ(τ): the pull back onto ξ the field
  has learned (the target's k is the config's);
- the same R² for a ridge regression from (observation.state over the history, a[s−1]) to ξ' fitted on the first
  70 % of the episodes and scored on the others (``state_ridge_r2``): what proprioception and the last action alone
  predict.

The checkpoint's processors normalise the frames and actions, as lerobot-eval's would.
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
from lerobot_tdp.tube import tube_width

TRAIN_SHARE = 0.7
STATE_KEY = "observation.state"


def expert_steps(obs_type: str, seeds: range) -> dict[str, np.ndarray]:
    """The expert's frames, their actions (N, A) and episode index (N,); ``first`` marks each episode's frame 0."""
    task = PushTTask()
    frames, episode, first = [], [], []
    for i, seed in enumerate(seeds):
        record = task.run_expert_episode(obs_type, seed).frames
        frames += record
        episode += [i] * len(record)
        first += [True] + [False] * (len(record) - 1)
    keys = [k for k in frames[0] if k.startswith("observation.")]
    out = {key: np.stack([f[key] for f in frames]) for key in keys}
    out["action"] = np.stack([f["action"] for f in frames]).astype(np.float32)
    out["episode"], out["first"] = np.array(episode), np.array(first)
    return out


def normalised(driver: PolicyDriver, steps: dict[str, np.ndarray], batch_size: int = 256) -> dict[str, torch.Tensor]:
    """The frames and actions through the checkpoint's pre-processor: what the policy is conditioned on."""
    parts: dict[str, list[torch.Tensor]] = {}
    keys = [*driver.input_keys, "action"]
    for start in range(0, len(steps["action"]), batch_size):
        batch = {}
        for key in keys:
            value = torch.from_numpy(steps[key][start : start + batch_size])
            if key in driver.image_keys:  # (B, H, W, C) uint8 → (B, C, H, W) in [0, 1]
                value = value.permute(0, 3, 1, 2).float() / 255.0
            batch[key] = value
        out = driver.preprocessor(batch)
        for key in keys:
            parts.setdefault(key, []).append(out[key].cpu())
    return {key: torch.cat(value) for key, value in parts.items()}


def history_indices(first: np.ndarray, n_obs_steps: int) -> torch.Tensor:
    """(N, n_obs_steps) frame indices of each step's observation history, oldest first, the episode's first frame
    repeated before it (as LeRobot's loader pads a window that starts before the episode)."""
    start = np.maximum.accumulate(np.where(first, np.arange(len(first)), 0))  # (N,) each frame's episode start
    offsets = np.arange(1 - n_obs_steps, 1)  # (S,)
    return torch.from_numpy(np.maximum(np.arange(len(first))[:, None] + offsets, start[:, None]))


# Weak penalties for the few proprioceptive inputs: two steps of the agent's position are nearly collinear, and the
# motion is their small difference, which a penalty of 0.1 on standardised inputs already shrinks (R² 0.55 → 0.53).
PROPRIO_ALPHAS = (1e-3, 1e-2, 0.1, 1.0)


def probe(checkpoint: Path, steps: dict[str, np.ndarray]) -> dict:
    driver = PolicyDriver(checkpoint)
    if driver.policy.config.type != "tdp":
        raise ValueError(f"{checkpoint} is a {driver.policy.config.type!r} policy; only tdp has a streaming field")
    config, model = driver.policy.config, driver.policy.inference_model.eval()
    data = normalised(driver, steps)
    history = history_indices(steps["first"], config.n_obs_steps)  # (N, S)
    with torch.inference_mode():
        cond = torch.cat(
            [
                model.encode({key: data[key][history[start : start + 256]] for key in driver.input_keys})
                for start in range(0, len(data["action"]), 256)
            ]
        )  # (N, D)
    now = np.flatnonzero(~steps["first"])  # steps s with a[s−1] in the same episode
    xi, xi_next = data["action"][now - 1], data["action"][now]  # (S, A)
    step_px = torch.from_numpy(steps["action"][now] - steps["action"][now - 1]).norm(dim=-1)  # (S,)
    px_per_unit = step_px / (xi_next - xi).norm(dim=-1).clamp_min(1e-9)  # (S,) along each step

    def velocity(a: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
        with torch.inference_mode():
            return model.unet.velocity(a, tau, cond[now])  # (S, A)

    scores = field_scores(velocity, xi, xi_next, px_per_unit, config)
    episode = steps["episode"][now]
    train = episode < np.quantile(np.unique(episode), TRAIN_SHARE)
    states = data[STATE_KEY][history[now]].numpy().reshape(len(now), -1)  # (S, n_obs_steps · state_dim)
    proprio = np.concatenate([states, xi.numpy()], axis=1)
    xi_dot = (xi_next - xi) / config.stream_dtau  # (S, A)
    ridge = ridge_r2(proprio, xi_dot.numpy(), train, alphas=PROPRIO_ALPHAS)
    return {"steps": len(now), **scores, "state_ridge_r2": ridge}


def field_scores(velocity, xi: torch.Tensor, xi_next: torch.Tensor, px_per_unit: torch.Tensor, config) -> dict:
    """The scores above for a field ``velocity(a (S, A), τ (S,)) → (S, A)`` on the demonstration steps
    ``xi`` = a[s−1] → ``xi_next`` = a[s] (S, A), normalised; ``px_per_unit`` (S,) turns a move into pixels."""
    dtau = config.stream_dtau
    xi_dot = (xi_next - xi) / dtau  # (S, A)
    generator = torch.Generator().manual_seed(0)
    per_tick, v_all = [], []
    for j in range(1, config.n_action_steps + 1):
        tau = torch.full((len(xi),), (j - 1) * dtau)  # (S,)
        sigma = float(tube_width(tau[0], config.sigma0, config.k))  # σ(τ), the tube's width there
        u = torch.randn(xi.shape, generator=generator)
        u = u / u.norm(dim=-1, keepdim=True)  # (S, A) unit directions
        v = velocity(xi, tau)  # (S, A)
        v_off = velocity(xi + sigma * u, tau)  # (S, A)
        v_all.append(v)
        per_tick.append(
            {
                "tick": j,
                "feedforward_r2": _r2(v, xi_dot),
                "feedforward_gain": float((v * xi_dot).sum() / (xi_dot * xi_dot).sum()),
                "move_px": float((v.norm(dim=-1) * dtau * px_per_unit).mean()),
                "contraction_k": float((-(v_off - v) * u).sum(dim=-1).mean() / sigma),
            }
        )
    v = torch.cat(v_all)
    target = xi_dot.repeat(config.n_action_steps, 1)
    return {
        "feedforward_r2": _r2(v, target),
        "feedforward_gain": float((v * target).sum() / (target * target).sum()),
        "move_px": float(np.mean([t["move_px"] for t in per_tick])),
        "demo_move_px": float((xi_dot.norm(dim=-1) * dtau * px_per_unit).mean()),
        "contraction_k": float(np.mean([t["contraction_k"] for t in per_tick])),
        "target_k": config.k,
        "per_tick": per_tick,
    }


def _r2(prediction: torch.Tensor, target: torch.Tensor) -> float:
    return float(1 - (prediction - target).pow(2).sum() / (target - target.mean(0)).pow(2).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", type=Path, action="append", required=True)
    parser.add_argument("--seeds", type=int, nargs=2, default=(50000, 50020), metavar=("FIRST", "END"))
    parser.add_argument("--obs_type", default="image", choices=["image", "state"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    steps = expert_steps(args.obs_type, range(*args.seeds))
    print(json.dumps({"frames": len(steps["action"]), "episodes": args.seeds[1] - args.seeds[0]}), flush=True)
    for checkpoint in args.checkpoint:
        print(json.dumps({str(checkpoint): probe(checkpoint, steps)}), flush=True)


if __name__ == "__main__":
    main()
