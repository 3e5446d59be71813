"""Fetch pick-and-place: the scripted expert's success and episode lengths on seeds it was not written on (clean
and with the knock-away disturbance), and the env's speed on one core. Writes
``examples/results/fetch_pick_place_expert.json``.

    python examples/fetch_pick_place_expert.py --num_seeds=500     # seeds 20000+ (~2 min)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from lerobot_tdp.envs.fetch_pick_place import MAX_EPISODE_STEPS, FetchPickPlaceEnv, run_expert


def expert_outcomes(seeds, disturbance: bool) -> dict:
    env = FetchPickPlaceEnv(render_mode=None, disturbance=disturbance)
    success, lengths, displaced = [], [], []
    for seed in seeds:
        ok, ticks, _ = run_expert(seed, env=env)
        success.append(ok)
        lengths.append(ticks)
        displaced.append(bool(env.displacements))
    lengths_ok = np.array(lengths)[np.array(success)]
    return {
        "episodes": len(success),
        "pc_success": 100.0 * float(np.mean(success)),
        "pc_displaced": 100.0 * float(np.mean(displaced)),
        "length_mean": float(lengths_ok.mean()),
        "length_p50": float(np.median(lengths_ok)),
        "length_p90": float(np.percentile(lengths_ok, 90)),
        "length_max": int(lengths_ok.max()),
        "failed_seeds": [s for s, ok in zip(seeds, success, strict=True) if not ok],
    }


def env_steps_per_s(steps: int = 3000) -> float:
    env = FetchPickPlaceEnv(render_mode=None, disturbance=True)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    started = time.perf_counter()
    for t in range(steps):
        if env.step(rng.uniform(-1, 1, 4))[2] or t % MAX_EPISODE_STEPS == MAX_EPISODE_STEPS - 1:
            env.reset(seed=t)
    return steps / (time.perf_counter() - started)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num_seeds", type=int, default=500)
    parser.add_argument("--first_seed", type=int, default=20000)
    parser.add_argument("--out", type=Path, default=Path("examples/results/fetch_pick_place_expert.json"))
    args = parser.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.num_seeds))
    results = {
        "command": f"python examples/fetch_pick_place_expert.py --num_seeds={args.num_seeds}",
        "date": time.strftime("%Y-%m-%d"),
        "seeds": [seeds[0], seeds[-1]],
        "clean": expert_outcomes(seeds, disturbance=False),
        "disturbed": expert_outcomes(seeds, disturbance=True),
        "env_steps_per_s_one_core": env_steps_per_s(),
    }
    args.out.write_text(json.dumps(results, indent=1))
    print(json.dumps({k: v for k, v in results.items() if k != "command"}, indent=1))


if __name__ == "__main__":
    main()
