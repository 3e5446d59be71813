"""Per-tick select_action latency and training throughput: TDP vs LeRobot's DiffusionPolicy, side by side.

Both policies get the state Push-T inputs (observation.state 2 + observation.environment_state 16), the
same U-Net widths, horizon 16 / 8 executed / 2 observations, and run in this one process on the same
inputs. Latency is per control tick (one select_action call, batch 1), split into chunk-boundary ticks
(TDP: DDIM init; DP: a new chunk) and the other ticks (TDP: one streaming step; DP: a queue pop).
Throughput is forward + backward + AdamW step on a synthetic batch (data loading excluded).
With ``--obs=image`` both get image Push-T's inputs instead (one 96×96 camera cropped to 84 + observation.state,
a ResNet-18 per camera without pretrained weights), TDP with and without ``channels_last`` and DP with its model
converted to channels-last as well, so the memory format is not what separates them.

    python examples/benchmark_latency.py                     # paper-sized widths and the CPU preset
    python examples/benchmark_latency.py --obs=image --widths 64,128,256 --threads 2 --batch_size 32
    python examples/benchmark_latency.py --widths 64,128,256 --ticks 200 --threads 1
    python examples/benchmark_latency.py --compile           # also TDP with --policy.compile_model=true

With ``--checkpoint`` it times trained checkpoints instead, each given as its directory followed by the
``--policy.*`` overrides lerobot-eval would get, one after the other in this process, ``--repeats`` rounds, and
prints each figure's range over the rounds (encoder vs the rest of the tick, one thread):

    python examples/benchmark_latency.py --repeats 2 \
        --checkpoint "<work>/train/tdp_run/checkpoints/005000/pretrained_model" \
        --checkpoint "<work>/train/tdp_run/checkpoints/005000/pretrained_model --policy.inference_mode=open_loop_stream"
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import time
from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

from lerobot_tdp import TDPConfig, TDPPolicy
from lerobot_tdp.benchmarks import checkpoint_tick_latency, summarise_ms, tick_latencies

INPUTS = {
    "state": {
        "observation.state": PolicyFeature(FeatureType.STATE, (2,)),
        "observation.environment_state": PolicyFeature(FeatureType.ENV, (16,)),
    },
    "image": {
        "observation.image": PolicyFeature(FeatureType.VISUAL, (3, 96, 96)),
        "observation.state": PolicyFeature(FeatureType.STATE, (2,)),
    },
}
OUTPUTS = {"action": PolicyFeature(FeatureType.ACTION, (2,))}
IMAGE_OPTIONS = {"crop_shape": (84, 84), "pretrained_backbone_weights": None}  # nothing to download


def make_policies(obs: str, widths: tuple[int, ...], compile_tdp: bool) -> dict[str, torch.nn.Module]:
    common = {"input_features": dict(INPUTS[obs]), "output_features": dict(OUTPUTS), "down_dims": widths}
    common |= {"device": "cpu", **(IMAGE_OPTIONS if obs == "image" else {})}
    policies = {
        "tdp (DDIM-2)": TDPPolicy(TDPConfig(**common, num_inference_steps=2)),
        "tdp (DDIM-2, no_grad)": TDPPolicy(TDPConfig(**common, num_inference_steps=2)),
        "tdp (DDIM-10)": TDPPolicy(TDPConfig(**common, num_inference_steps=10)),
        # the field reads the chunk-start observation, so the ticks inside a chunk skip the encoder
        "tdp (DDIM-2, open_loop_stream)": TDPPolicy(
            TDPConfig(**common, num_inference_steps=2, inference_mode="open_loop_stream")
        ),
    }
    if obs == "image":
        policies["tdp (DDIM-2, contiguous)"] = TDPPolicy(
            TDPConfig(**common, num_inference_steps=2, channels_last=False)
        )
    if compile_tdp:
        policies["tdp (DDIM-2, compile_model)"] = TDPPolicy(
            TDPConfig(**common, num_inference_steps=2, compile_model=True)
        )

    def diffusion(steps: int) -> DiffusionPolicy:
        cfg = DiffusionConfig(
            **common,
            horizon=16,
            n_action_steps=8,
            n_obs_steps=2,
            noise_scheduler_type="DDIM",
            num_inference_steps=steps,
        )
        return DiffusionPolicy(cfg)

    for steps in (10, 100):
        policies[f"diffusion (DDIM-{steps})"] = diffusion(steps)
    if obs == "image":  # LeRobot's DP has no option for it: its weights converted, its inputs left as they come
        policies["diffusion (DDIM-10, channels-last)"] = diffusion(10).to(memory_format=torch.channels_last)
    return {name: p.eval() for name, p in policies.items()}


def train_throughput(policy, inputs: dict, batch_size: int, steps: int, warmup: int = 3) -> float:
    """Samples per second of forward + backward + optimizer step."""
    g = torch.Generator().manual_seed(0)
    horizon = len(policy.config.action_delta_indices)
    batch = {
        k: torch.rand(batch_size, policy.config.n_obs_steps, *ft.shape, generator=g) * 2 - 1 for k, ft in inputs.items()
    }
    batch["action"] = torch.rand(batch_size, horizon, 2, generator=g) * 2 - 1
    batch["action_is_pad"] = torch.zeros(batch_size, horizon, dtype=torch.bool)
    policy.train()
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-4)
    for i in range(warmup + steps):
        if i == warmup:
            start = time.perf_counter()
        loss, _ = policy.forward(dict(batch))
        opt.zero_grad()
        loss.backward()
        opt.step()
        if hasattr(policy, "update"):
            policy.update()
    policy.eval()
    return batch_size * steps / (time.perf_counter() - start)


CHECKPOINT_FIGURES = ("mean", "encoder_mean", "p99")  # checkpoint_tick_latency's keys, in the table's order


def checkpoint_rounds(specs: list[str], ticks: int, repeats: int) -> dict[str, dict]:
    """Each spec ("DIR [--policy.x=y ...]") timed ``repeats`` times, the specs taking turns so that the machine's
    drift reaches them alike: {spec: {"checkpoint", "overrides", "rounds": [{figure: ms}, ...]}}."""
    rows = {}
    for spec in specs:
        checkpoint, *overrides = shlex.split(spec)
        if not (Path(checkpoint) / "config.json").is_file():
            raise FileNotFoundError(f"--checkpoint {spec!r}: {checkpoint} holds no config.json")
        rows[spec] = {"checkpoint": checkpoint, "overrides": overrides, "rounds": []}
    for _ in range(repeats):
        for row in rows.values():
            measured = checkpoint_tick_latency(Path(row["checkpoint"]), row["overrides"], ticks)
            row["rounds"].append({k: measured[k] for k in (*CHECKPOINT_FIGURES, "max", "rest_mean", "rest_p99")})
    return rows


def checkpoint_table(rows: dict[str, dict]) -> str:
    """Markdown: one row per spec, each figure as its min – max over the rounds."""

    def span(row: dict, key: str) -> str:
        values = [r[key] for r in row["rounds"]]
        low, high = min(values), max(values)
        return f"{low:.1f}" if round(low, 1) == round(high, 1) else f"{low:.1f} – {high:.1f}"

    lines = ["| checkpoint | overrides | mean tick (ms) | encoder mean (ms) | p99 tick (ms) |", "|---|---|---|---|---|"]
    for row in rows.values():
        parts = Path(row["checkpoint"]).parts  # <run>/checkpoints/<step>/pretrained_model names itself by run and step
        name = f"{parts[-4]} @ {parts[-2]}" if len(parts) >= 4 and parts[-3] == "checkpoints" else row["checkpoint"]
        figures = " | ".join(span(row, k) for k in CHECKPOINT_FIGURES)
        lines.append(f"| {name} | {' '.join(row['overrides']) or '–'} | {figures} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--obs", choices=sorted(INPUTS), default="state", help="state or image Push-T's inputs")
    parser.add_argument("--widths", action="append", help="comma-separated U-Net widths (repeatable)")
    parser.add_argument("--ticks", type=int, default=400, help="measured ticks per policy (multiple of 8)")
    parser.add_argument("--warmup", type=int, default=16)
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads (a control loop's core)")
    parser.add_argument("--batch_size", type=int, default=64)
    parser.add_argument("--train_steps", type=int, default=10)
    parser.add_argument(
        "--compile",
        action="store_true",
        help="add TDP with --policy.compile_model=true (its compile time is reported, not timed)",
    )
    parser.add_argument(
        "--checkpoint",
        action="append",
        help='a trained checkpoint to time instead: "DIR [--policy.x=y ...]" (repeatable; one thread)',
    )
    parser.add_argument("--repeats", type=int, default=1, help="rounds over the --checkpoint list")
    parser.add_argument("--out", type=Path, default=Path("outputs/benchmarks/latency.json"))
    args = parser.parse_args()
    if args.checkpoint:
        rows = checkpoint_rounds(args.checkpoint, args.ticks, args.repeats)
        print(checkpoint_table(rows))
        meta = {"machine": f"{platform.processor() or platform.machine()}, 1 thread", "torch": torch.__version__}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({**meta, "date": time.strftime("%Y-%m-%d"), "checkpoints": rows}, indent=1))
        print(f"\nwrote {args.out}")
        return
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    all_widths = [tuple(int(w) for w in s.split(",")) for s in (args.widths or ["256,512,1024", "64,128,256"])]
    inputs = INPUTS[args.obs]
    shapes = {k: ft.shape for k, ft in inputs.items()}
    results = {
        "obs": args.obs,
        "machine": f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} thread(s)",
        "torch": torch.__version__,
        "date": time.strftime("%Y-%m-%d"),
        "configs": {},
    }
    for widths in all_widths:
        rows = {}
        for name, policy in make_policies(args.obs, widths, args.compile).items():
            grad_mode = torch.no_grad if "no_grad" in name else torch.inference_mode
            compile_start = time.perf_counter()
            if policy.config.type == "tdp" and policy.config.compile_model:  # compile outside the timed ticks
                tick_latencies(policy, shapes, 8, warmup=8)
            compile_s = time.perf_counter() - compile_start
            seconds, boundary = tick_latencies(policy, shapes, args.ticks, args.warmup, grad_mode=grad_mode)
            params = sum(p.numel() for n, p in policy.named_parameters() if not n.startswith("ema."))
            rows[name] = {
                "params_M": params / 1e6,
                "all_ticks_ms": summarise_ms(seconds),
                "boundary_ticks_ms": summarise_ms(seconds[boundary]),
                "other_ticks_ms": summarise_ms(seconds[~boundary]),
                "ticks_ms": [round(float(x) * 1e3, 4) for x in seconds],
                "train_samples_per_s": train_throughput(policy, inputs, args.batch_size, args.train_steps),
            }
            if compile_s > 0.01:
                rows[name]["compile_s"] = compile_s
        results["configs"]["x".join(map(str, widths))] = rows
        print(f"\n### U-Net widths {widths}  ({results['machine']})\n")
        print(
            "| policy | params (M) | tick mean / p50 / p99 / max (ms) | boundary mean / p99 | other ticks mean / p99 "
            "| train samples/s |"
        )
        print("|---|---|---|---|---|---|")
        for name, r in rows.items():
            a, b, o = r["all_ticks_ms"], r["boundary_ticks_ms"], r["other_ticks_ms"]
            print(
                f"| {name} | {r['params_M']:.1f} | {a['mean']:.2f} / {a['p50']:.2f} / {a['p99']:.2f} / {a['max']:.2f} "
                f"| {b['mean']:.2f} / {b['p99']:.2f} | {o['mean']:.2f} / {o['p99']:.2f} "
                f"| {r['train_samples_per_s']:.0f} |"
            )
        tdp, dp = rows["tdp (DDIM-2)"], rows["diffusion (DDIM-10)"]
        print(
            "\np99 tick latency tdp / diffusion(DDIM-10) = "
            f"{tdp['all_ticks_ms']['p99'] / dp['all_ticks_ms']['p99']:.2f}; "
            f"train throughput tdp / diffusion = {tdp['train_samples_per_s'] / dp['train_samples_per_s']:.2f}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
