"""Where tactile checkpoints' crushes start, in closed loop (README, tactile step 30).

    python examples/tactile_closed_loop.py --policies=tdp,tdp_dagger_pull --episodes=100
    python examples/tactile_closed_loop.py --policies=tdp_dagger_pull --warm_start_strength=0.1

Each checkpoint (the benchmark's evaluated copy, deadband included, in ``--eval_dir``) drives the clean task on
validation seeds 50000+ in-process, one episode per seed with the torch seed set to the env's, while the expert
labels every tick from the state the policy reached (``lerobot-tdp-collect``'s DAgger path; nothing of it is
saved). Printed per checkpoint: successes, and at the chunk boundaries on the box (every ``n_action_steps`` ticks,
a squeeze above 0.05 N) how far the fresh hand-height target jumps from the previous tick's; then, for each failed
episode, the tick its last squeeze-up burst starts, the boundary jumps of more than 4 mm before it, and how closely
the policy's squeeze rate followed the expert's label over that burst.
"""

from __future__ import annotations

import argparse

import numpy as np

from lerobot_tdp.dagger import PolicyDriver
from lerobot_tdp.envs.tactile_grasp import (
    GRIP_RANGE,
    SQUEEZE_RATE_MAX,
    TactileGraspEnv,
    TactileGraspTask,
    squeeze_exp,
    squeeze_log,
)

SQUEEZE_ON_BOX = 0.05  # N: a squeeze above this holds the box (the state's dim 7)
BIG_JUMP = 0.004  # m of hand-height jump at a boundary reported per failure
SQUEEZING = 0.02  # a squeeze rate above this (the deadband's edge) is part of a squeeze-up burst


def drive_episode(task: TactileGraspTask, driver: PolicyDriver, seed: int) -> dict[str, np.ndarray | bool]:
    emitted = []

    def drive(frame):
        action = driver(frame)
        emitted.append(action)
        return action

    drive.reset = driver.reset
    episode = task.run_expert_episode("state", seed=seed, driver=drive)
    squeeze = np.array([f["observation.state"][7] for f in episode.frames])  # (T,) the last command
    rate = np.clip(emitted[-1][3], -SQUEEZE_RATE_MAX, SQUEEZE_RATE_MAX)
    final = np.clip(squeeze_exp(squeeze_log(squeeze[-1]) + rate), *GRIP_RANGE)  # the last tick's command
    env = TactileGraspEnv(render_mode=None)
    env.reset(seed=seed)  # the episode's hidden box, as the env draws it
    crush_force = env.hidden.crush_force
    env.close()
    return {
        "success": episode.success,
        "crushed": bool(max(squeeze.max(), final) > crush_force),
        "policy": np.stack(emitted),  # (T, 4): hand target x, y, z and the squeeze rate the policy executed
        "label": np.stack([f["action"] for f in episode.frames]),  # (T, 4): the expert's, from the same states
        "squeeze": squeeze,
    }


def boundary_jumps(episode: dict, chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """(ticks, jumps in m) of the hand-height target at each chunk boundary while the pads squeeze the box."""
    z = episode["policy"][:, 2]  # (T,)
    ticks = np.arange(chunk, len(z), chunk)
    ticks = ticks[episode["squeeze"][ticks] > SQUEEZE_ON_BOX]
    return ticks, z[ticks] - z[ticks - 1]


def last_burst_start(episode: dict) -> int:
    rate = episode["policy"][:, 3]  # (T,)
    start = len(rate) - 1
    while start > 0 and rate[start - 1] > SQUEEZING:
        start -= 1
    return start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", required=True, help="comma-separated variant names of the tactile benchmark")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--warm_start_strength", type=float, default=0.25)
    parser.add_argument("--eval_dir", default="outputs/benchmark/tactile_grasp_cpu/eval")
    args = parser.parse_args()
    task = TactileGraspTask()
    overrides = ("--policy.boundary_init=warm_start", f"--policy.warm_start_strength={args.warm_start_strength}")
    for name in args.policies.split(","):
        driver = PolicyDriver(f"{args.eval_dir}/{name}_clean_4000_s50000_n100_policy", overrides)
        chunk = driver.policy.config.n_action_steps
        episodes = {seed: drive_episode(task, driver, seed) for seed in range(50000, 50000 + args.episodes)}
        jumps = np.abs(np.concatenate([boundary_jumps(e, chunk)[1] for e in episodes.values()]))
        successes = sum(e["success"] for e in episodes.values())
        crushes = sum(e["crushed"] for e in episodes.values())
        shares = " / ".join(f"{np.mean(jumps > m):.1%}" for m in (0.002, 0.004, 0.008))
        print(
            f"{name} (strength {args.warm_start_strength}): {successes} / {len(episodes)} succeed, {crushes} "
            f"crushed; {len(jumps)} boundaries on the box, hand-height jump > 2 / 4 / 8 mm: {shares}",
            flush=True,
        )
        for seed, episode in episodes.items():
            if not episode["success"]:
                print(f"  seed {seed}: {describe_failure(episode, chunk)}", flush=True)


def describe_failure(episode: dict, chunk: int) -> str:
    start = last_burst_start(episode)
    ticks, dz = boundary_jumps(episode, chunk)
    big = [f"t{t} {1000 * j:+.1f} mm" for t, j in zip(ticks, dz, strict=True) if abs(j) > BIG_JUMP and t <= start]
    burst = slice(start, None)
    policy, label = episode["policy"][burst, 3].sum(), episode["label"][burst, 3].sum()
    outcome = "crushed" if episode["crushed"] else "not crushed"
    jumps = ", ".join(big) or "none"
    return (f"{outcome}, {len(episode['squeeze'])} ticks, last squeeze-up burst from t{start} (rates summed: policy "
            f"{policy:+.2f}, expert's labels {label:+.2f}); boundary jumps > 4 mm before it: {jumps}")  # fmt: skip


if __name__ == "__main__":
    main()
