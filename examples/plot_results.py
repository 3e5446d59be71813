"""Figures for the README from the benchmark results and a trained checkpoint.

    python examples/plot_results.py scores examples/results/pusht_cpu.json
    python examples/plot_results.py latency examples/results/pusht_cpu.json --policies=tdp,diffusion,diffusion_ddpm100
    python examples/plot_results.py tube --checkpoint CKPT --dataset DATA_ROOT --episode 0 --chunk 3 \\
        --out examples/results/tactile_grasp_cpu_tube.png
    python examples/plot_results.py rollout --checkpoint CKPT --seed 100000 --chunk 3 --kick_offset 2 \\
        --out examples/results/pusht_cpu_rollout.png
    python examples/plot_results.py grasp --checkpoint CKPT --seed 100000 --disturbance [--overrides a=1,b=2] \\
        --out examples/results/tactile_grasp_cpu_episode.png
    python examples/plot_results.py curves examples/results/pusht_cpu_long.json

``scores``: success rate clean vs disturbed per policy. ``latency``: histogram of per-tick ``select_action``
latency (the ``ticks_ms`` the benchmark stored). ``tube``: the actions TDP streams over one chunk when fed,
tick by tick, the observations of a recorded demonstration, against that demonstration's actions (the
nominal trajectory ξ) and the training tube ξ ± σ(τ), σ(τ) = σ0·e^{−kτ}, in action units. ``rollout``: a
closed-loop Push-T (state) episode run twice from the same seed and noise, once with a block kick
``kick_offset`` ticks into chunk ``chunk``; over that chunk, the actions TDP streams with fresh observations
against the chunk's nominal trajectory (the same DDIM init streamed with the chunk-start observation held,
as an open-loop chunked policy would execute it) and the tube around it. ``grasp``: one closed-loop tactile
grasp episode: the commanded squeeze per tick against the force that holds the box (which the disturbance's pull
raises) and the crush force, with the slip the pads read and the chunk boundaries, so one can see whether the
squeeze rises on slip between boundaries. ``curves``: success and avg max reward against training steps and
training wall minutes, from a results file with learning curves (``--tier=cpu_long``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_scores(results_path: Path, out: Path) -> Path:
    results = json.loads(results_path.read_text())
    names = list(results["policies"])
    clean = [results["policies"][n]["clean"]["pc_success"] for n in names]
    disturbed = [results["policies"][n]["disturbed"]["pc_success"] for n in names]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(names)), 3.6))
    ax.bar(x - 0.2, clean, 0.4, label="clean", color="#4c72b0")
    ax.bar(x + 0.2, disturbed, 0.4, label="disturbed", color="#dd8452")
    for xi, (c, d) in enumerate(zip(clean, disturbed, strict=True)):
        ax.text(xi - 0.2, c + 0.5, f"{c:.0f}", ha="center", fontsize=8)
        ax.text(xi + 0.2, d + 0.5, f"{d:.0f}", ha="center", fontsize=8)
    ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("success (%)")
    n_eval = results.get("eval", {}).get("episodes") or results.get("budget", {}).get("eval_episodes")
    ax.set_title(f"{results_path.stem}: success over {n_eval} seeded episodes")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _latency_series(results: dict) -> dict[str, list[float]]:
    """Per-tick ms by policy, from a benchmark results file or from benchmark_latency.py's output."""
    if "policies" in results:
        return {
            name: e["latency_ms"]["ticks_ms"]
            for name, e in results["policies"].items()
            if e.get("latency_ms", {}).get("ticks_ms")
        }
    widths, rows = next(iter(results["configs"].items()))  # benchmark_latency.py: first width set
    return {f"{name} [{widths}]": r["ticks_ms"] for name, r in rows.items() if r.get("ticks_ms")}


def plot_latency(results_path: Path, out: Path, policies: list[str] | None = None) -> Path:
    """Histogram of per-tick latency; ``policies`` picks the series (default: all but the ablations)."""
    results = json.loads(results_path.read_text())
    series = _latency_series(results)
    if policies:
        missing = sorted(set(policies) - set(series))
        if missing:
            raise ValueError(f"{results_path} has no per-tick latencies for {missing}; it has {sorted(series)}.")
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    plotted = 0
    for name, ticks in series.items():
        if policies and name not in policies:
            continue
        if not policies and ("no_grad" in name or "ddim2" in name or "only" in name or "open_loop" in name):
            continue
        ticks = np.asarray(ticks)
        bins = np.logspace(np.log10(max(ticks.min(), 0.05)), np.log10(ticks.max() * 1.05), 40)
        ax.hist(
            ticks, bins=bins, histtype="step", linewidth=1.5, label=f"{name} (p99 {np.percentile(ticks, 99):.1f} ms)"
        )
        plotted += 1
    if not plotted:
        raise ValueError(f"{results_path} holds no per-tick latencies (latency_ms.ticks_ms); rerun the benchmark.")
    ax.set_xscale("log")
    ax.set_xlabel("select_action time per control tick (ms, 1 CPU thread)")
    ax.set_ylabel("ticks")
    ax.set_title("Per-tick latency: TDP streams between DDIM inits, DP pops a queue between chunks")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _load_tdp(checkpoint: Path):
    """A saved TDP policy in eval mode with its pre- and post-processors."""
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_tdp import TDPPolicy

    policy = TDPPolicy.from_pretrained(checkpoint).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    return policy, pre, post


def _tube_half_width(policy, half_range: np.ndarray) -> np.ndarray:
    """σ(τ_j) = σ0·e^{−kτ_j} over one chunk's ticks, in action units: (n_action_steps, A)."""
    import torch

    from lerobot_tdp.tube import tube_width

    taus = torch.arange(policy.config.n_action_steps, dtype=torch.float32) * policy.config.stream_dtau
    return tube_width(taus, policy.config.sigma0, policy.config.k).numpy()[:, None] * half_range


def streamed_chunk(checkpoint: Path, dataset_root: Path, episode: int, chunk: int):
    """Replay a recorded episode's observations through TDP from its start to the end of chunk ``chunk``;
    return (ticks, streamed actions, demo actions, tube half-width in action units, action names) over that
    chunk."""
    import torch
    from lerobot.datasets import LeRobotDataset

    policy, pre, post = _load_tdp(checkpoint)
    ds = LeRobotDataset("local/replay", root=dataset_root)
    ep = ds.meta.episodes[episode]
    start, stop = ep["dataset_from_index"], ep["dataset_to_index"]
    n = policy.config.n_action_steps
    first, last = chunk * n, (chunk + 1) * n
    if start + last > stop:
        raise ValueError(f"episode {episode} has {stop - start} frames; chunk {chunk} needs {last}.")
    torch.manual_seed(0)
    policy.reset()
    streamed, demo = [], []
    keys = list(policy.config.input_features)
    for t in range(last):
        frame = ds[start + t]
        obs = pre({**{k: frame[k].unsqueeze(0) for k in keys}, "task": [frame.get("task", "")]})  # batch of 1
        with torch.inference_mode():
            action = post(policy.select_action(obs))
        if t >= first:
            streamed.append(action[0].cpu().numpy())
            demo.append(frame["action"].numpy())
    stats = ds.meta.stats["action"]
    half_range = (np.asarray(stats["max"]) - np.asarray(stats["min"])) / 2  # min-max: 1 normalised unit
    sigma = _tube_half_width(policy, half_range)  # (n, A)
    names = ds.meta.features["action"].get("names") or [f"action[{d}]" for d in range(len(half_range))]
    return np.arange(first, last), np.stack(streamed), np.stack(demo), sigma, list(names)


def plot_tube(checkpoint: Path, dataset_root: Path, episode: int, chunk: int, out: Path, dims: list[int] | None):
    ticks, streamed, demo, sigma, names = streamed_chunk(checkpoint, dataset_root, episode, chunk)
    dims = dims or list(range(streamed.shape[1]))
    fig, axes = plt.subplots(1, len(dims), figsize=(3.4 * len(dims), 3.2), squeeze=False)
    for ax, d in zip(axes[0], dims, strict=True):
        ax.fill_between(
            ticks, demo[:, d] - sigma[:, d], demo[:, d] + sigma[:, d], color="#4c72b0", alpha=0.2, label="tube ξ ± σ(τ)"
        )
        ax.plot(ticks, demo[:, d], "o-", color="#4c72b0", label="demonstration ξ")
        ax.plot(ticks, streamed[:, d], "s-", color="#c44e52", label="TDP (DDIM init, then streamed)")
        ax.set_xlabel("control tick")
        ax.set_title(f"action[{d}]: {names[d]}", fontsize=9)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(
        f"One chunk (ticks {ticks[0]}–{ticks[-1]}) of demo episode {episode}, observations replayed", fontsize=9
    )
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def rollout_chunk(checkpoint: Path, seed: int, chunk: int, kick_offset: int | None):
    """One closed-loop Push-T (state) episode of TDP from ``reset(seed)`` up to the end of chunk ``chunk``,
    with one block kick ``kick_offset`` ticks into that chunk (none if None). Returns (ticks, streamed
    actions (n, 2), nominal chunk (n, 2), tube half-width (n, 2), kick info or None), in action units (px)."""
    import torch

    from lerobot_tdp.envs.disturbances import KickSchedule, PushTKickWrapper
    from lerobot_tdp.envs.pusht import make_pusht_env, observation_to_frame

    policy, pre, post = _load_tdp(checkpoint)
    if policy.config.boundary_init != "noise" or policy.config.inference_mode != "tdp":
        raise ValueError("the rollout figure needs boundary_init='noise' and inference_mode='tdp'.")
    n = policy.config.n_action_steps
    first = chunk * n
    if kick_offset is not None and not 0 < kick_offset < n:
        raise ValueError(f"kick_offset must be in [1, n_action_steps - 1 = {n - 1}], got {kick_offset}.")
    schedule = (
        KickSchedule(num_kicks=1, first_step=first + kick_offset, last_step=first + kick_offset)
        if kick_offset is not None
        else KickSchedule(num_kicks=0)
    )
    env = PushTKickWrapper(make_pusht_env("state"), schedule)
    obs, _ = env.reset(seed=seed)
    torch.manual_seed(seed)
    policy.reset()
    streamed, nominal, kick = [], None, None
    for t in range(first + n):
        frame = {k: torch.from_numpy(v).unsqueeze(0) for k, v in observation_to_frame(obs).items()}
        batch = pre({**frame, "task": [""]})
        with torch.inference_mode():
            if t == first:  # the open-loop chunk streams the very init the policy executes (any candidate rule)
                noise = torch.randn(policy.model.noise_shape(1), generator=torch.Generator().manual_seed(seed + t))
                action = policy.select_action(batch, noise=noise)  # (1, A), normalised
                nominal = post(policy.predict_action_chunk(batch, init=action)[0]).cpu().numpy()  # (n, A)
            else:
                action = policy.select_action(batch)
            action = post(action)[0].cpu().numpy()  # (A,)
        if t >= first:
            streamed.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        kick = info.get("kick", kick)
        if (terminated or truncated) and t < first + n - 1:
            raise ValueError(f"seed {seed}: the episode ended at tick {t}, before chunk {chunk} was over.")
    sigma = _tube_half_width(policy, _action_half_range(checkpoint))  # (n, A)
    return np.arange(first, first + n), np.stack(streamed), nominal, sigma, kick


def _action_half_range(checkpoint: Path) -> np.ndarray:
    """Half the min-max action range the checkpoint's normaliser maps to [-1, 1] (one normalised unit)."""
    from safetensors.torch import load_file

    for path in sorted(Path(checkpoint).glob("policy_*processor_step_*.safetensors")):
        stats = load_file(path)
        if "action.min" in stats:
            return ((stats["action.max"] - stats["action.min"]) / 2).numpy()
    raise ValueError(f"{checkpoint} holds no min-max action statistics (normalization_mapping ACTION must be MIN_MAX).")


def plot_rollout(checkpoint: Path, seed: int, chunk: int, kick_offset: int, out: Path) -> Path:
    ticks, kicked, nominal, sigma, kick = rollout_chunk(checkpoint, seed, chunk, kick_offset)
    _, calm, calm_nominal, _, _ = rollout_chunk(checkpoint, seed, chunk, None)
    if kick is None:
        raise ValueError(
            f"seed {seed}: no kick could be placed at tick {ticks[0] + kick_offset} (block near the agent "
            "or the edge); choose another seed or offset."
        )
    if not np.allclose(nominal, calm_nominal, atol=1e-3):
        raise RuntimeError("the two rollouts diverged before the kick; the figure needs a deterministic policy.")
    deviation = np.linalg.norm(kicked - calm, axis=1)
    print(
        f"kick during tick {kick['step']}'s env step: displacement {[f'{x:.1f}' for x in kick['displacement']]} px, "
        f"rotation {kick['rotation']:.2f} rad; |kicked - unkicked| action per tick (px): "
        f"{[f'{x:.1f}' for x in deviation]}"
    )
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for d, ax in enumerate(axes[:2]):
        ax.fill_between(
            ticks,
            nominal[:, d] - sigma[:, d],
            nominal[:, d] + sigma[:, d],
            color="#4c72b0",
            alpha=0.2,
            label="tube around the nominal chunk",
        )
        ax.plot(ticks, nominal[:, d], "o-", color="#4c72b0", label="nominal chunk (chunk-start obs.)")
        ax.plot(ticks, calm[:, d], "^--", color="#55a868", label="TDP streamed, no kick")
        ax.plot(ticks, kicked[:, d], "s-", color="#c44e52", label="TDP streamed, block kicked")
        ax.axvline(kick["step"] + 0.5, color="k", linestyle=":", label="kick (first seen next tick)")
        ax.set_xlabel("control tick")
        ax.set_title(f"action {'xy'[d]} (px)", fontsize=9)
    axes[0].legend(fontsize=7)
    axes[2].plot(ticks, deviation, "s-", color="#c44e52")
    axes[2].axvline(kick["step"] + 0.5, color="k", linestyle=":")
    axes[2].set_xlabel("control tick")
    axes[2].set_title("|kicked − unkicked| streamed action (px)", fontsize=9)
    fig.suptitle(
        f"Closed-loop Push-T rollout, seed {seed}, chunk {chunk}: block kicked by "
        f"{np.linalg.norm(kick['displacement']):.0f} px / {kick['rotation']:.2f} rad "
        f"after tick {kick['step']}'s action",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def grasp_episode(checkpoint: Path, seed: int, disturbance: bool, overrides: list[str] | None = None) -> dict:
    """One closed-loop tactile grasp episode of a checkpoint: per tick the commanded squeeze, the slip speed the
    pads read, whether both pads touch the box, the force that holds it and the crush force (hidden from the
    policy), boundary ticks."""
    from lerobot_tdp.dagger import PolicyDriver
    from lerobot_tdp.envs.tactile_grasp import GRAVITY, TactileGraspEnv, observation_to_frame

    driver = PolicyDriver(checkpoint, tuple(overrides or ()))
    env = TactileGraspEnv(disturbance=disturbance, render_mode=None)
    obs, _ = env.reset(seed=seed)
    h = env.hidden
    driver.reset(0)  # torch's seed 0 whatever the episode, as the figures in the README were made
    trace = {"squeeze": [], "slip": [], "touch": [], "hold": [], "lift_mm": []}
    info = {}
    for _ in range(300):
        action = driver(observation_to_frame(obs))
        obs, _, terminated, _, info = env.step(action)
        load = 1.0 + (h.pull_fraction if info["disturbed"] else 0.0)
        trace["squeeze"].append(float(env.command[3]))  # the squeeze commanded (in rate mode: after the rate)
        trace["slip"].append(env.slip_speed())
        trace["touch"].append(env.both_pads_touch())
        trace["hold"].append(load * h.mass * GRAVITY / (2 * h.friction))
        trace["lift_mm"].append(1e3 * info["lift"])
        if terminated:
            break
    chunk = driver.policy.config.n_action_steps
    return {**{k: np.array(v) for k, v in trace.items()}, "crush": h.crush_force, "chunk": chunk,
            "success": bool(info["is_success"]), "crushed": bool(info["crushed"])}  # fmt: skip


def plot_grasp(checkpoint: Path, seed: int, disturbance: bool, out: Path, overrides: list[str] | None = None) -> Path:
    ep = grasp_episode(checkpoint, seed, disturbance, overrides)
    ticks = np.arange(len(ep["squeeze"]))
    outcome = "success" if ep["success"] else ("crushed" if ep["crushed"] else "not lifted")
    print(f"seed {seed}: {outcome} after {len(ticks)} ticks; peak squeeze {ep['squeeze'].max():.2f} N, "
          f"crush force {ep['crush']:.2f} N, holding force {ep['hold'][-1]:.2f} N")  # fmt: skip
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.2), sharex=True, height_ratios=[2, 1])
    top.plot(ticks, ep["squeeze"], color="#4c72b0", label="commanded squeeze (TDP)")
    top.plot(ticks, ep["hold"], color="#55a868", linestyle="--", label="force that holds the box")
    top.axhline(ep["crush"], color="#c44e52", linestyle=":", label="crush force")
    top.set_ylim(-0.5, max(ep["crush"], ep["squeeze"].max()) * 1.15)
    top.set_ylabel("N")
    bottom.plot(ticks, ep["slip"], color="#dd8452", label="slip the pads read (cm/s)")
    bottom.plot(ticks, ep["lift_mm"] / 10, color="#8172b2", label="box lift (cm)")
    bottom.set_ylabel("cm/s, cm")
    bottom.set_xlabel("control tick (50 Hz)")
    for ax in (top, bottom):
        for b in range(0, len(ticks), ep["chunk"]):
            ax.axvline(b, color="0.85", linewidth=0.6, zorder=0)
        ax.legend(fontsize=7, loc="upper left")
    top.set_title(f"Tactile grasp, seed {seed}{' (pulled down once lifted)' if disturbance else ''}: {outcome}; "
                  f"grey lines: chunk boundaries (every {ep['chunk']} ticks)", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_curves(results_path: Path, out: Path) -> Path:
    results = json.loads(results_path.read_text())
    curves = results.get("curves")
    if not curves:
        raise ValueError(f"{results_path} has no learning curves ('curves'); run a tier with curve_steps.")
    fig, axes = plt.subplots(2, 2, figsize=(10, 6))
    for name, points in curves.items():
        steps = [p["step"] for p in points]
        minutes = [p["train_wall_min"] for p in points]
        for col, metric in enumerate(("pc_success", "avg_max_reward")):
            for condition, style in (("clean", "-"), ("disturbed", "--")):
                values = [p[condition][metric] for p in points]
                axes[0, col].plot(steps, values, style, marker="o", label=f"{name} {condition}")
                if all(m is not None for m in minutes):
                    axes[1, col].plot(minutes, values, style, marker="o", label=f"{name} {condition}")
            axes[0, col].set_xlabel("training steps")
            axes[1, col].set_xlabel("training wall minutes (2 CPU cores)")
            for row in (0, 1):
                axes[row, col].set_ylabel("success (%)" if metric == "pc_success" else "avg max reward")
    axes[0, 0].legend(fontsize=6, ncol=2)
    fig.suptitle(f"{results_path.stem}: learning curves", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="figure", required=True)
    for name in ("scores", "latency", "curves"):
        p = sub.add_parser(name)
        p.add_argument("results", type=Path)
        p.add_argument("--out", type=Path, default=None)
        if name == "latency":
            p.add_argument("--policies", default=None, help="comma-separated series to plot")
    p = sub.add_parser("rollout")
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--seed", type=int, default=100000)
    p.add_argument("--chunk", type=int, default=3)
    p.add_argument("--kick_offset", type=int, default=2)
    p.add_argument("--out", type=Path, required=True)
    p = sub.add_parser("grasp")
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--seed", type=int, default=100000)
    p.add_argument("--disturbance", action="store_true")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--overrides", default="", help="policy config overrides, e.g. boundary_init=warm_start,k=2")
    p = sub.add_parser("tube")
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--dataset", type=Path, required=True)
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--chunk", type=int, default=2)
    p.add_argument("--dims", type=int, nargs="*", default=None)
    p.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if args.figure == "scores":
        out = plot_scores(args.results, args.out or args.results.with_name(args.results.stem + "_scores.png"))
    elif args.figure == "latency":
        out = plot_latency(
            args.results,
            args.out or args.results.with_name(args.results.stem + "_latency.png"),
            args.policies.split(",") if args.policies else None,
        )
    elif args.figure == "curves":
        out = plot_curves(args.results, args.out or args.results.with_name(args.results.stem + "_curves.png"))
    elif args.figure == "grasp":
        overrides = [f"--{o}" for o in args.overrides.split(",") if o]
        out = plot_grasp(args.checkpoint, args.seed, args.disturbance, args.out, overrides)
    elif args.figure == "rollout":
        out = plot_rollout(args.checkpoint, args.seed, args.chunk, args.kick_offset, args.out)
    else:
        out = plot_tube(args.checkpoint, args.dataset, args.episode, args.chunk, args.out, args.dims)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
