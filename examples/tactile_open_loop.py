"""What tactile checkpoints emit, open loop on the expert's own demonstrations (README, tactile step 29).

    python examples/tactile_open_loop.py --policies=tdp,tdp_dagger_pull --episodes=20

Each checkpoint (the benchmark's evaluated copy, deadband included, in ``--eval_dir``) is fed the expert's
frames of validation seeds 50000+ in order, with the warm start it is evaluated with; nothing it emits is
executed. Printed per checkpoint: on the ticks where the expert holds a squeeze on the box (rate 0), how often the
policy's squeeze rate is below −0.02 (easing) or above +0.02 (creeping) and its sum per episode; on the ticks
where the expert squeezes up, the bias and RMS error of the policy's rate.
"""

from __future__ import annotations

import argparse

import numpy as np

from lerobot_tdp.dagger import PolicyDriver
from lerobot_tdp.envs.tactile_grasp import TactileGraspTask

WARM_START = ("--policy.boundary_init=warm_start", "--policy.warm_start_strength=0.25")
SQUEEZE_ON_BOX = 0.05  # N: a squeeze above this holds the box (the state's dim 7)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", required=True, help="comma-separated run names of the tactile benchmark")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--eval_dir", default="outputs/benchmark/tactile_grasp_cpu/eval")
    args = parser.parse_args()
    task = TactileGraspTask()
    episodes = [task.run_expert_episode("state", seed=50000 + i) for i in range(args.episodes)]
    for name in args.policies.split(","):
        driver = PolicyDriver(f"{args.eval_dir}/{name}_clean_4000_s50000_n100_policy", WARM_START)
        hold, up_error = [], []
        for episode in episodes:
            driver.reset(episode.seed)
            for frame in episode.frames:
                rate, expert_rate = float(driver(frame)[3]), float(frame["action"][3])
                if frame["observation.state"][7] > SQUEEZE_ON_BOX and abs(expert_rate) < 1e-6:
                    hold.append(rate)
                elif expert_rate > 1e-6:
                    up_error.append(rate - expert_rate)
        hold, up_error = np.array(hold), np.array(up_error)
        easing, creeping = np.mean(hold < -0.02), np.mean(hold > 0.02)
        print(f"{name}: {len(hold)} hold ticks, easing {easing:.1%}, creeping {creeping:.1%}, "
              f"sum per episode {hold.sum() / len(episodes):+.3f}; {len(up_error)} squeeze-up ticks, bias "
              f"{up_error.mean():+.4f}, rms {np.sqrt(np.mean(up_error**2)):.4f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
