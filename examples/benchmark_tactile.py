"""Does touch help? TDP on the tactile grasp task with and without ``observation.tactile``, same data and budget,
clean and disturbed, through the real CLIs.

    python examples/benchmark_tactile.py --tier=cpu      # ~75 min on 2 CPU cores
    python examples/benchmark_tactile.py --tier=smoke    # a minute; what the test suite runs

Collects (or reuses) tactile-expert demos with ``lerobot-tdp-collect --task=tactile_grasp``, trains ``tdp``
twice with ``lerobot-train`` (the second with ``--policy.drop_input_features='["observation.tactile"]'``,
otherwise identical: dataset, steps, batch, seed, widths), evaluates both with ``lerobot-eval
--env.type=tactile_grasp`` on the same seeds, without and with the disturbance (a downward pull during the
lift). LeRobot's Diffusion Policy is not run here: it reads only ``observation.state``,
``observation.environment_state`` and images, so on this task it would be tactile-blind by construction.
Results: ``examples/results/tactile_grasp_<tier>.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import shutil
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from lerobot_tdp.benchmarks import (
    checkpoint_tick_latency,
    eval_scores,
    markdown_table,
    run_cli,
    train_samples_per_s,
    write_results,
)

BIN = Path(sys.executable).parent
EVAL_SEED = 100000
# Trained runs: name → extra lerobot-train flags. Evaluated policies: name → (run, extra lerobot-eval flags);
# inference variants reuse the run's weights.
RUNS = {"tdp": [], "tdp_no_tactile": ['--policy.drop_input_features=["observation.tactile"]']}
POLICIES = {
    "tdp": ("tdp", []),
    "tdp_warm_start": ("tdp", ["--policy.boundary_init=warm_start"]),
    "tdp_stream_only": ("tdp", ["--policy.inference_mode=stream_only"]),
    "tdp_no_tactile": ("tdp_no_tactile", []),
    "tdp_no_tactile_warm_start": ("tdp_no_tactile", ["--policy.boundary_init=warm_start"]),
}
INPUT_SHAPES = {"observation.state": (8,), "observation.tactile": (2304,)}


@dataclass
class Tier:
    episodes: int
    steps: int
    batch_size: int
    widths: tuple[int, ...]
    lr: float
    warmup: int
    eval_episodes: int
    episode_length: int = 300
    num_workers: int = 1
    latency_ticks: int = 400


TIERS = {
    "smoke": Tier(
        episodes=3,
        steps=4,
        batch_size=4,
        widths=(32, 64),
        lr=1e-3,
        warmup=1,
        eval_episodes=2,
        episode_length=30,
        num_workers=0,
        latency_ticks=16,
    ),
    "cpu": Tier(episodes=150, steps=4000, batch_size=64, widths=(64, 128, 256), lr=3e-4, warmup=200, eval_episodes=50),
}


def train_args(tier: Tier, data: Path, out: Path) -> list[str]:
    widths = "[" + ",".join(map(str, tier.widths)) + "]"
    return [
        "--policy.type=tdp",
        f"--policy.down_dims={widths}",
        f"--policy.optimizer_lr={tier.lr}",
        f"--policy.scheduler_warmup_steps={tier.warmup}",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=local/tactile_grasp_state",
        f"--dataset.root={data}",
        f"--steps={tier.steps}",
        f"--batch_size={tier.batch_size}",
        f"--num_workers={tier.num_workers}",
        f"--save_freq={tier.steps}",
        f"--log_freq={max(1, tier.steps // 20)}",
        "--seed=1000",
        f"--output_dir={out}",
    ]


def evaluate(checkpoint: Path, overrides: list[str], tier: Tier, disturbed: bool, out: Path) -> dict:
    cmd = [
        str(BIN / "lerobot-eval"),
        f"--policy.path={checkpoint}",
        *overrides,
        "--env.type=tactile_grasp",
        f"--env.disturbance={str(disturbed).lower()}",
        f"--env.episode_length={tier.episode_length}",
        f"--eval.n_episodes={tier.eval_episodes}",
        f"--eval.batch_size={tier.eval_episodes}",
        "--eval.use_async_envs=false",
        "--eval.recording=true",
        "--policy.device=cpu",
        f"--seed={EVAL_SEED}",
        f"--output_dir={out}",
    ]
    return eval_scores(cmd, out, tier.eval_episodes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tier", choices=sorted(TIERS), default="cpu")
    parser.add_argument("--work_dir", type=Path, default=None, help="default: outputs/benchmark_tactile_<tier>")
    parser.add_argument("--output", type=Path, default=None, help="default: examples/results/tactile_grasp_<tier>.json")
    args = parser.parse_args()
    tier = TIERS[args.tier]
    work = args.work_dir or Path(f"outputs/benchmark_tactile_{args.tier}")
    output = args.output or Path(f"examples/results/tactile_grasp_{args.tier}.json")
    start = time.time()

    data = work / "data"
    if not (data / "meta" / "collection.json").exists():
        run_cli(
            [
                str(BIN / "lerobot-tdp-collect"),
                "--task=tactile_grasp",
                "--obs_type=state",
                f"--num_episodes={tier.episodes}",
                "--seed=0",
                f"--root={data}",
                "--num_workers=2",
                "--overwrite=true",
            ],
            work / "collect.log",
        )
    collection = json.loads((data / "meta" / "collection.json").read_text())

    runs = {}
    for name, extra in RUNS.items():
        out = work / "train" / name
        log_path = work / "train" / f"{name}.log"
        checkpoint = out / "checkpoints" / "last" / "pretrained_model"
        if not checkpoint.exists():
            shutil.rmtree(out, ignore_errors=True)
            _, peak = run_cli([str(BIN / "lerobot-train"), *train_args(tier, data, out), *extra], log_path)
            (work / "train" / f"{name}.peak_mb").write_text(f"{peak:.0f}")
        print(f"[{time.time() - start:6.0f}s] trained {name}", flush=True)
        runs[name] = {
            "checkpoint": checkpoint,
            "train_samples_per_s": train_samples_per_s(log_path.read_text()),
            "train_peak_memory_mb": float((work / "train" / f"{name}.peak_mb").read_text()),
            "lerobot_train_overrides": extra,
        }

    policies = {}
    for name, (run_name, overrides) in POLICIES.items():
        run = runs[run_name]
        scores = {}
        for mode in ("clean", "disturbed"):
            eval_dir = work / "eval" / f"{name}_{mode}"
            shutil.rmtree(eval_dir, ignore_errors=True)
            scores[mode] = evaluate(run["checkpoint"], overrides, tier, mode == "disturbed", eval_dir)
            print(f"[{time.time() - start:6.0f}s] {name} {mode}: {scores[mode]}", flush=True)
        policies[name] = {
            **scores,
            "latency_ms": checkpoint_tick_latency(run["checkpoint"], overrides, INPUT_SHAPES, tier.latency_ticks),
            **{k: v for k, v in run.items() if k != "checkpoint"},
            "lerobot_eval_overrides": overrides,
        }

    results = {
        "command": shlex.join([Path(sys.executable).name, *sys.argv]),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores",
        "date": time.strftime("%Y-%m-%d"),
        "dataset": {
            "task": "tactile_grasp",
            "obs_type": "state",
            "episodes": tier.episodes,
            "expert_attempts": collection["attempts"],
            "seed": 0,
        },
        "budget": {
            **asdict(tier),
            "matched": "same dataset, steps, batch, seed, LR schedule and widths; the only "
            "difference is observation.tactile removed from the inputs of the tdp_no_tactile run",
        },
        "eval": {"seed": EVAL_SEED, "episodes": tier.eval_episodes},
        "policies": policies,
        "wall_clock_min": (time.time() - start) / 60,
    }
    write_results(results, output)
    output.with_suffix(".md").write_text(markdown_table(results) + "\n")
    print(markdown_table(results))


if __name__ == "__main__":
    main()
