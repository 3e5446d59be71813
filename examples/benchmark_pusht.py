"""Side-by-side benchmark on Push-T (state): TDP vs LeRobot's Diffusion Policy, same data and budget,
clean and disturbed, through the real CLIs.

    python examples/benchmark_pusht.py --tier=cpu      # ~70 min on 2 CPU cores
    python examples/benchmark_pusht.py --tier=gpu      # paper-sized widths, needs CUDA
    python examples/benchmark_pusht.py --tier=smoke    # minutes; what the test suite runs

Steps: collect (or reuse) demos with ``lerobot-tdp-collect``; train ``tdp`` and ``diffusion`` once each with
``lerobot-train`` on the same dataset, steps, batch, LR schedule and U-Net widths; evaluate every policy
variant with ``lerobot-eval`` on the same seeds, on ``pusht`` and on ``pusht_disturbed`` (seeded block
kicks); measure per-tick latency in-process on the trained weights. Inference variants reuse the trained
weights through CLI overrides. Results: ``examples/results/pusht_<tier>.json`` and ``.md``.

Tuning pass (same data and budget, one training-side change per policy, see ``RUNS``)::

    python examples/benchmark_pusht.py --tier=cpu --results=examples/results/pusht_cpu_tuning.json \
        --compare_with=examples/results/pusht_cpu.json \
        --policies=tdp_sigma0_0.2,tdp_sigma0_0.2_warm_start,tdp_sigma0_0.2_stream_only,diffusion_sample,\
diffusion_sample_ddim2,diffusion_sample_n4

Matched: dataset, steps, batch size, LR and cosine schedule with warm-up, betas and weight decay, U-Net
widths, horizon 16 / 8 executed / 2 observations, normalisation (ENV min-max for both). Not matched:
DP's LeRobot preset optimizer is Adam, TDP's AdamW (same β, weight decay 1e-6); DP's convolutional U-Net
over the 16-step horizon has more parameters at equal widths.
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
    comparisons_table,
    eval_scores,
    markdown_table,
    run_cli,
    train_samples_per_s,
    write_results,
)

BIN = Path(sys.executable).parent
NORMALIZATION = '{"VISUAL": "MEAN_STD", "STATE": "MIN_MAX", "ENV": "MIN_MAX", "ACTION": "MIN_MAX"}'
INPUT_SHAPES = {"observation.state": (2,), "observation.environment_state": (16,)}


@dataclass
class Tier:
    episodes: int
    steps: int
    batch_size: int
    widths: tuple[int, ...]
    lr: float
    warmup: int
    eval_episodes: int  # all run as one batch: lerobot 0.6.1's --eval.recording supports a single rollout
    episode_length: int = 300
    kick_first_step: int = 20
    kick_last_step: int = 150
    device: str = "cpu"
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
        episode_length=24,
        kick_first_step=3,
        kick_last_step=12,
        num_workers=0,
        latency_ticks=16,
    ),
    "cpu": Tier(episodes=100, steps=6000, batch_size=64, widths=(64, 128, 256), lr=3e-4, warmup=200, eval_episodes=50),
    "gpu": Tier(
        episodes=200,
        steps=60000,
        batch_size=256,
        widths=(256, 512, 1024),
        lr=1e-4,
        warmup=500,
        eval_episodes=100,
        device="cuda",
        num_workers=8,
    ),
}

# trained run → (policy type, extra lerobot-train overrides). Every run gets the same data and budget.
RUNS = {
    "tdp": ("tdp", []),
    "diffusion": ("diffusion", []),
    # Tuning pass, one training-side change per policy aimed at its weak spot (--policies=<tuning names>):
    # a wider tube for TDP's boundary errors, sample prediction for DP's few-step denoising.
    "tdp_sigma0_0.2": ("tdp", ["--policy.sigma0=0.2"]),
    "diffusion_sample": ("diffusion", ["--policy.prediction_type=sample"]),
}
DP_DDIM10 = ["--policy.noise_scheduler_type=DDIM", "--policy.num_inference_steps=10"]
DP_DDIM2 = ["--policy.noise_scheduler_type=DDIM", "--policy.num_inference_steps=2"]
# name → (trained run, lerobot-eval overrides). Inference variants reuse the run's weights.
POLICIES = {
    "tdp": ("tdp", []),
    "tdp_ddim10": ("tdp", ["--policy.num_inference_steps=10"]),
    "tdp_warm_start": ("tdp", ["--policy.boundary_init=warm_start"]),
    "diffusion": ("diffusion", DP_DDIM10),
    "diffusion_ddim2": ("diffusion", DP_DDIM2),
    "diffusion_ddpm100": ("diffusion", ["--policy.noise_scheduler_type=DDPM", "--policy.num_inference_steps=100"]),
    # Re-planning every 4 ticks instead of 8: the usual lever for a chunked policy's reactivity, given to both.
    "diffusion_n4": ("diffusion", [*DP_DDIM10, "--policy.n_action_steps=4"]),
    "tdp_n4": ("tdp", ["--policy.n_action_steps=4"]),
    "tdp_stream_only": ("tdp", ["--policy.inference_mode=stream_only"]),
    "tdp_open_loop_stream": ("tdp", ["--policy.inference_mode=open_loop_stream"]),
    "tdp_diffusion_only": ("tdp", ["--policy.inference_mode=diffusion_only"]),
}
TUNING = {
    "tdp_sigma0_0.2": ("tdp_sigma0_0.2", []),
    "tdp_sigma0_0.2_warm_start": ("tdp_sigma0_0.2", ["--policy.boundary_init=warm_start"]),
    "tdp_sigma0_0.2_stream_only": ("tdp_sigma0_0.2", ["--policy.inference_mode=stream_only"]),
    "diffusion_sample": ("diffusion_sample", DP_DDIM10),
    "diffusion_sample_ddim2": ("diffusion_sample", DP_DDIM2),
    "diffusion_sample_n4": ("diffusion_sample", [*DP_DDIM10, "--policy.n_action_steps=4"]),
}
ALL_POLICIES = {**POLICIES, **TUNING}
EVAL_SEED = 100000
# (a, b, condition) reported as paired differences on the same seeds: the goals, then the tuned variants.
COMPARISONS = [
    ("tdp", "diffusion", "clean"),
    ("tdp", "tdp_ddim10", "clean"),
    ("diffusion_ddim2", "diffusion", "clean"),
    ("tdp", "diffusion", "disturbed"),
    ("tdp_warm_start", "diffusion", "disturbed"),
    ("tdp_warm_start", "tdp_ddim10", "clean"),
    ("tdp_stream_only", "diffusion", "clean"),
    ("tdp_stream_only", "diffusion", "disturbed"),
    ("diffusion_n4", "tdp_warm_start", "clean"),
    ("tdp_warm_start", "diffusion_n4", "disturbed"),
    ("tdp_warm_start", "diffusion_ddpm100", "disturbed"),
    ("tdp_open_loop_stream", "tdp", "disturbed"),
    # tuning pass: each tuned run against its untuned self, then the tuned policies against each other
    ("tdp_sigma0_0.2", "tdp", "clean"),
    ("tdp_sigma0_0.2", "tdp", "disturbed"),
    ("tdp_sigma0_0.2_warm_start", "tdp_warm_start", "clean"),
    ("tdp_sigma0_0.2_warm_start", "tdp_warm_start", "disturbed"),
    ("diffusion_sample", "diffusion", "clean"),
    ("diffusion_sample", "diffusion", "disturbed"),
    ("diffusion_sample_n4", "diffusion_n4", "clean"),
    ("diffusion_sample_n4", "diffusion_n4", "disturbed"),
    ("diffusion_sample_ddim2", "diffusion_sample", "clean"),
    ("tdp", "diffusion_sample_ddim2", "clean"),
    ("tdp", "diffusion_sample_ddim2", "disturbed"),
    ("tdp_sigma0_0.2_warm_start", "diffusion_sample_n4", "clean"),
    ("tdp_sigma0_0.2_warm_start", "diffusion_sample_n4", "disturbed"),
]


def train_args(run: str, tier: Tier, data: Path, out: Path) -> list[str]:
    kind, run_overrides = RUNS[run]
    widths = "[" + ",".join(map(str, tier.widths)) + "]"
    common = [
        f"--policy.type={kind}",
        f"--policy.down_dims={widths}",
        f"--policy.optimizer_lr={tier.lr}",
        f"--policy.scheduler_warmup_steps={tier.warmup}",
        f"--policy.device={tier.device}",
        "--policy.push_to_hub=false",
        f"--policy.normalization_mapping={NORMALIZATION}",
        "--dataset.repo_id=local/pusht_state",
        f"--dataset.root={data}",
        f"--steps={tier.steps}",
        f"--batch_size={tier.batch_size}",
        f"--num_workers={tier.num_workers}",
        f"--save_freq={tier.steps}",
        f"--log_freq={max(1, tier.steps // 20)}",
        "--seed=1000",
        f"--output_dir={out}",
    ]
    if kind == "diffusion":  # Diffusion Policy's Push-T shape (LeRobot's default is horizon 64 / 32)
        common += ["--policy.horizon=16", "--policy.n_action_steps=8", "--policy.n_obs_steps=2"]
    return common + run_overrides


def evaluate(checkpoint: Path, overrides: list[str], tier: Tier, disturbed: bool, out: Path) -> dict:
    env_args = (
        [
            "--env.type=pusht_disturbed",
            f"--env.kick_first_step={tier.kick_first_step}",
            f"--env.kick_last_step={tier.kick_last_step}",
        ]
        if disturbed
        else ["--env.type=pusht"]
    )
    cmd = [
        str(BIN / "lerobot-eval"),
        f"--policy.path={checkpoint}",
        *overrides,
        *env_args,
        "--env.obs_type=environment_state_agent_pos",
        f"--env.episode_length={tier.episode_length}",
        f"--eval.n_episodes={tier.eval_episodes}",
        f"--eval.batch_size={tier.eval_episodes}",
        "--eval.use_async_envs=false",
        "--eval.recording=true",
        f"--policy.device={tier.device}",
        f"--seed={EVAL_SEED}",
        f"--output_dir={out}",
    ]
    return eval_scores(cmd, out, tier.eval_episodes)


def comparison_pool(results: dict, compare_with: Path | None) -> tuple[dict, list[tuple[str, str, str]]]:
    """This run's policies plus those of ``compare_with`` (checked to share the eval seeds and episode count),
    and the COMPARISONS that involve at least one policy of this run."""
    pool = results
    if compare_with is not None:
        other = json.loads(Path(compare_with).read_text())
        for key in ("eval_seed", "eval_episodes", "episode_length"):
            if other["budget"].get(key) != results["budget"][key]:
                raise ValueError(
                    f"{compare_with}: budget['{key}'] = {other['budget'].get(key)!r}, this run has "
                    f"{results['budget'][key]!r}; paired comparisons need the same seeds."
                )
        pool = {**results, "policies": {**other["policies"], **results["policies"]}}
    pairs = [p for p in COMPARISONS if p[0] in results["policies"] or p[1] in results["policies"]]
    return pool, pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tier", choices=sorted(TIERS), default="cpu")
    parser.add_argument("--work_dir", type=Path, default=None, help="default outputs/benchmark/pusht_<tier>")
    parser.add_argument("--results", type=Path, default=None, help="default examples/results/pusht_<tier>.json")
    parser.add_argument(
        "--compare_with",
        type=Path,
        default=None,
        help="results file of the same tier and eval seeds whose policies join the paired comparisons",
    )
    parser.add_argument(
        "--policies",
        default=",".join(POLICIES),
        help="comma-separated names from " + ",".join(ALL_POLICIES) + " (default: all but the tuning pass)",
    )
    args = parser.parse_args()
    tier = TIERS[args.tier]
    names = args.policies.split(",")
    unknown = sorted(set(names) - set(ALL_POLICIES))
    if unknown:
        parser.error(f"unknown policies {unknown}; choose from {list(ALL_POLICIES)}")
    work = args.work_dir or Path("outputs/benchmark") / f"pusht_{args.tier}"
    results_path = args.results or Path("examples/results") / f"pusht_{args.tier}.json"
    started = time.time()

    data = work / "data"
    if not (data / "meta" / "collection.json").exists():
        run_cli(
            [
                str(BIN / "lerobot-tdp-collect"),
                "--task=pusht",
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
    for run in sorted({ALL_POLICIES[n][0] for n in names}):
        out = work / "train" / run
        checkpoint = out / "checkpoints" / f"{tier.steps:06d}" / "pretrained_model"
        log_path = work / "train" / f"{run}.log"
        if not checkpoint.exists():
            if out.exists():
                raise FileExistsError(f"{out} holds an unfinished run; remove it or finish it with --resume=true.")
            t0 = time.time()
            _, peak = run_cli([str(BIN / "lerobot-train"), *train_args(run, tier, data, out)], log_path)
            (work / "train" / f"{run}.json").write_text(json.dumps({"wall_s": time.time() - t0, "peak_rss_mb": peak}))
        stats = json.loads((work / "train" / f"{run}.json").read_text())
        runs[run] = {"checkpoint": checkpoint, "samples_per_s": train_samples_per_s(log_path.read_text()), **stats}
        print(
            f"[{run}] trained: {runs[run]['samples_per_s']:.0f} samples/s, {stats['wall_s'] / 60:.1f} min", flush=True
        )

    policies = {}
    for name in names:
        run, overrides = ALL_POLICIES[name]
        checkpoint = runs[run]["checkpoint"]
        entry = {"train_run": run, "train_overrides": RUNS[run][1], "eval_overrides": overrides}
        for condition in ("clean", "disturbed"):
            out = work / "eval" / f"{name}_{condition}"
            if out.exists():
                shutil.rmtree(out)
            entry[condition] = evaluate(checkpoint, overrides, tier, condition == "disturbed", out)
        entry["latency_ms"] = checkpoint_tick_latency(checkpoint, overrides, INPUT_SHAPES, tier.latency_ticks)
        entry["train_samples_per_s"] = runs[run]["samples_per_s"]
        entry["train_peak_rss_mb"] = runs[run]["peak_rss_mb"]
        policies[name] = entry
        print(
            f"[{name}] clean {entry['clean']}  disturbed {entry['disturbed']}  latency {entry['latency_ms']}",
            flush=True,
        )

    lengths = [e["length"] for e in collection["episodes"] if e["saved"]]
    results = {
        "command": shlex.join([Path(sys.executable).name, *sys.argv]),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores" + (", CUDA" if tier.device == "cuda" else ""),
        "date": time.strftime("%Y-%m-%d"),
        "dataset": {
            "task": "pusht",
            "obs_type": "state",
            "episodes": len(lengths),
            "frames": int(sum(lengths)),
            "expert_attempts": collection["attempts"],
            "seed": collection["seed"],
        },
        "budget": {
            **{k: v for k, v in asdict(tier).items() if k != "latency_ticks"},
            "widths": list(tier.widths),
            "eval_seed": EVAL_SEED,
            "wall_min": (time.time() - started) / 60,
        },
        "policies": policies,
    }
    comparisons = comparisons_table(*comparison_pool(results, args.compare_with))
    write_results(results, results_path, extra_markdown=comparisons)
    print(
        "\n"
        + markdown_table(results)
        + "\n\n"
        + comparisons
        + f"\n\nwrote {results_path} and {results_path.with_suffix('.md')}"
    )


if __name__ == "__main__":
    main()
