"""Figures of the tactile grasp task: env speed, the tactile expert and tactile-blind fixed-force grasps.

    python examples/tactile_grasp_baselines.py --num_seeds=200

Prints env steps/s on one core (without and with the two cameras), then success / crush rates over seeds
0..N-1, clean and with the disturbance (a downward pull during the lift), and writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from datetime import date
from pathlib import Path

import numpy as np
import torch

from lerobot_tdp.envs.tactile_grasp import TactileGraspEnv
from lerobot_tdp.experts.tactile_grasp_expert import FixedForceGrasp, TactileGraspExpert

BLIND_FORCES = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0)


def run_episode(env: TactileGraspEnv, controller, seed: int) -> dict:
    env.reset(seed=seed)
    controller.reset(seed)
    for step in range(1, 301):  # noqa: B007  (the episode length, used after the loop)
        _, _, terminated, truncated, info = env.step(controller.act(env))
        if terminated or truncated:
            break
    return {"success": bool(info["is_success"]), "crushed": bool(info["crushed"]), "steps": step}


def rates(env: TactileGraspEnv, controller, seeds: range) -> dict:
    episodes = [run_episode(env, controller, s) for s in seeds]
    ok = [e["steps"] for e in episodes if e["success"]]
    return {
        "success": float(np.mean([e["success"] for e in episodes])),
        "crushed": float(np.mean([e["crushed"] for e in episodes])),
        "mean_steps_success": float(np.mean(ok)) if ok else None,
        "failed_seeds": [s for s, e in zip(seeds, episodes, strict=True) if not e["success"]],
    }


def steps_per_second(obs_type: str, n_steps: int) -> float:
    env = TactileGraspEnv(obs_type=obs_type, render_mode=None)
    expert = TactileGraspExpert()
    env.reset(seed=0)
    expert.reset(0)
    done, seed, start = 0, 0, time.perf_counter()
    while done < n_steps:
        _, _, terminated, _, _ = env.step(expert.act(env))
        done += 1
        if terminated:
            seed += 1
            env.reset(seed=seed)
            expert.reset(seed)
    elapsed = time.perf_counter() - start
    env.close()
    return n_steps / elapsed


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num_seeds", type=int, default=200)
    parser.add_argument("--speed_steps", type=int, default=3000)
    parser.add_argument("--output", type=Path, default=Path("examples/results/tactile_grasp_baselines.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds = range(args.num_seeds)
    results = {
        "command": f"python examples/tactile_grasp_baselines.py --num_seeds={args.num_seeds}",
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, 1 core",
        "date": date.today().isoformat(),
        "env_steps_per_s": {
            "state": steps_per_second("agent_pos", args.speed_steps),
            "cameras": steps_per_second("pixels_agent_pos", args.speed_steps // 5),
        },
    }
    print(
        f"env steps/s: {results['env_steps_per_s']['state']:.0f} without cameras, "
        f"{results['env_steps_per_s']['cameras']:.0f} with two 96x96 cameras"
    )
    for mode, disturbance in (("clean", False), ("disturbed", True)):
        env = TactileGraspEnv(disturbance=disturbance, render_mode=None)
        table = {"expert": rates(env, TactileGraspExpert(), seeds)}
        for force in BLIND_FORCES:
            table[f"fixed_{force:g}N"] = rates(env, FixedForceGrasp(force), seeds)
        results[mode] = table
        for name, r in table.items():
            print(
                f"{mode:9s} {name:10s} success {r['success']:6.1%}  crushed {r['crushed']:6.1%}  "
                f"mean steps {r['mean_steps_success'] or float('nan'):6.1f}"
            )
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=1))
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
