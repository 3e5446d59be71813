"""Pieces of the benchmarks in ``examples/``: tick-latency measurement, metrics read back from
``lerobot-eval`` / ``lerobot-train`` outputs, and the results schema."""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import subprocess
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

SCORE_KEYS = ("pc_success", "avg_max_reward", "mean_steps_success")
LATENCY_KEYS = ("mean", "p99", "max")


# ---- running the CLIs -------------------------------------------------------------------------------------
def run_cli(cmd: list[str], log_path: Path, env: dict | None = None, mode: str = "w") -> tuple[str, float]:
    """Run a CLI offline (``env``: the child's environment, default this one), writing its output to ``log_path``
    (``mode="a"`` appends); return the output and the child's peak RSS (MB). A non-zero exit raises with the
    command and the log's tail."""
    env = {**(env or os.environ), "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, mode) as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
    output = log_path.read_text(errors="replace")  # a child's progress bars may leave a split UTF-8 sequence
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise RuntimeError(f"{shlex.join(cmd)} exited {code}; see {log_path}:\n{output[-3000:]}")
    return output, usage.ru_maxrss / 1024


def log_path_for(out: Path) -> Path:
    """``out``'s log beside it: ``<out>.log``. Not ``out.with_suffix``, which cuts a name at its last dot (the
    evaluations of ``tdp_ws0.1`` and ``tdp_ws0.05`` would share ``tdp_ws0.log``)."""
    return out.parent / f"{out.name}.log"


def eval_scores(eval_cmd: list[str], out: Path, n_episodes: int, env: dict | None = None) -> dict[str, float]:
    """Run a ``lerobot-eval`` command that evaluates ``n_episodes`` in one batch with
    ``--eval.recording=true --output_dir=out``; return its scores with the mean steps to success."""
    run_cli(eval_cmd, log_path_for(out), env=env)
    info = json.loads((out / "eval_info.json").read_text())
    recording = next(out.rglob("meta/info.json")).parent.parent
    if n_episodes > 1:
        recording = recording.parent  # one dataset per sub-env: <recordings>/<task>/env_i
    lengths = episode_lengths_from_recording(recording, n_episodes, n_episodes)
    return scores_from_eval(info, lengths)


# ---- latency ---------------------------------------------------------------------------------------------
def tick_latencies(
    policy, input_shapes: dict[str, tuple], ticks: int, warmup: int = 16, seed: int = 0, grad_mode=torch.inference_mode
):
    """Seconds per ``select_action`` call (batch 1, random normalised inputs, under ``grad_mode``, as
    lerobot-eval calls it) and whether each measured tick was a chunk boundary (every ``n_action_steps``
    ticks from the episode start)."""
    g = torch.Generator().manual_seed(seed)
    policy.eval()
    policy.reset()
    times, boundary = [], []
    for t in range(warmup + ticks):
        obs = {k: torch.rand(1, *shape, generator=g) * 2 - 1 for k, shape in input_shapes.items()}
        start = time.perf_counter()
        with grad_mode():
            policy.select_action(obs)
        elapsed = time.perf_counter() - start
        if t >= warmup:
            times.append(elapsed)
            boundary.append(t % policy.config.n_action_steps == 0)
    return np.array(times), np.array(boundary)


def observation_encoder_call(policy) -> tuple[object, str] | None:
    """The (object, method name) that encodes observations when ``policy`` acts: TDP's acting encoder, which
    runs every tick; LeRobot Diffusion Policy's global conditioning (state + cameras), which runs at chunk
    boundaries. None for other policies."""
    if hasattr(policy, "inference_model"):
        return policy.inference_model.encoder, "encode_steps"
    if hasattr(policy, "diffusion") and hasattr(policy.diffusion, "_prepare_global_conditioning"):
        return policy.diffusion, "_prepare_global_conditioning"
    return None


@contextmanager
def timing_observation_encoder(policy):
    """Within the block, the seconds every observation-encoding call takes are appended to the yielded list
    (empty for a policy ``observation_encoder_call`` does not know)."""
    spent: list[float] = []
    target = observation_encoder_call(policy)
    if target is None:
        yield spent
        return
    owner, name = target
    original = getattr(owner, name)

    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent.append(time.perf_counter() - start)

    # An instance attribute shadows the method; deleting it restores the class's.
    object.__setattr__(owner, name, timed)
    try:
        yield spent
    finally:
        object.__delattr__(owner, name)


def tick_encoder_latencies(
    policy, input_shapes: dict[str, tuple], ticks: int, warmup: int = 16, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Seconds per ``select_action`` tick (as ``tick_latencies``) and, per tick, the seconds of it spent encoding
    observations (``observation_encoder_call``; zeros where the policy's encoder is unknown or idle that tick)."""
    per_tick: list[float] = []
    with timing_observation_encoder(policy) as spent:
        original_select = policy.select_action

        def select_and_sum(*args, **kwargs):
            before = len(spent)
            out = original_select(*args, **kwargs)
            per_tick.append(sum(spent[before:]))
            return out

        policy.select_action = select_and_sum
        try:
            seconds, _ = tick_latencies(policy, input_shapes, ticks, warmup, seed)
        finally:
            del policy.select_action
    return seconds, np.array(per_tick[warmup:])


def summarise_ms(seconds: np.ndarray) -> dict[str, float]:
    ms = np.asarray(seconds) * 1e3
    return {
        "mean": float(ms.mean()),
        "p50": float(np.percentile(ms, 50)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
    }


def checkpoint_tick_latency(checkpoint: Path, overrides: list[str], ticks: int) -> dict[str, float]:
    """Mean / p99 / max ms per ``select_action`` tick of a saved policy (1 thread, CPU, random normalised inputs of
    the shapes its config lists), with the same ``--policy.*`` overrides lerobot-eval got; the mean / p99 ms per
    tick spent encoding observations (``encoder_*``) and in the rest of the tick (``rest_*``: the field or the
    denoiser, queues); every tick's ms under ``ticks_ms`` (for histograms)."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class

    torch.set_num_threads(1)
    cli = [o.replace("--policy.", "--") for o in overrides if o.startswith("--policy.")]
    config = PreTrainedConfig.from_pretrained(checkpoint, cli_overrides=cli)
    config.device = "cpu"
    policy = get_policy_class(config.type).from_pretrained(checkpoint, config=config)
    input_shapes = {key: tuple(ft.shape) for key, ft in config.input_features.items()}
    seconds, encoder = tick_encoder_latencies(policy, input_shapes, ticks)
    summary = {k: v for k, v in summarise_ms(seconds).items() if k in LATENCY_KEYS}
    split = {f"encoder_{k}": v for k, v in summarise_ms(encoder).items() if k in ("mean", "p99")}
    split |= {f"rest_{k}": v for k, v in summarise_ms(seconds - encoder).items() if k in ("mean", "p99")}
    return {**summary, **split, "ticks_ms": [round(float(s) * 1e3, 4) for s in seconds]}


# ---- metrics from CLI outputs --------------------------------------------------------------------------------
def episode_lengths_from_recording(recording_dir: Path, num_episodes: int, batch_size: int) -> list[int]:
    """Episode lengths, in lerobot-eval's episode order, from ``--eval.recording=true`` datasets.

    With ``batch_size`` B > 1 lerobot-eval records sub-env i into ``env_i``; episode b·B + i of the eval is
    the b-th episode of ``env_i``.
    """
    recording_dir = Path(recording_dir)
    roots = [recording_dir] if batch_size == 1 else [recording_dir / f"env_{i}" for i in range(batch_size)]
    per_env = [_recorded_lengths(root) for root in roots]
    lengths = []
    for index in range(num_episodes):
        batch, env = divmod(index, batch_size)
        if batch >= len(per_env[env]):
            raise ValueError(
                f"Recording {roots[env]} has {len(per_env[env])} episodes, episode {index} needs {batch + 1}."
            )
        lengths.append(per_env[env][batch])
    return lengths


def _recorded_lengths(root: Path) -> list[int]:
    import pandas as pd

    files = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"No recorded episodes under {root}/meta/episodes.")
    episodes = pd.concat([pd.read_parquet(f, columns=["episode_index", "length"]) for f in files])
    return [int(n) for n in episodes.sort_values("episode_index")["length"]]


def scores_from_eval(eval_info: dict, lengths: list[int] | None = None) -> dict:
    """pc_success and avg_max_reward of lerobot-eval's ``eval_info.json``, the mean number of steps over the
    successful episodes (NaN when none succeeded or lengths are unknown), and every episode's outcome under
    ``episodes`` (``success``, ``max_reward``, in lerobot-eval's episode order) for paired comparisons."""
    overall = eval_info["overall"]
    successes = [bool(s) for task in eval_info["per_task"] for s in task["metrics"]["successes"]]
    max_rewards = [float(r) for task in eval_info["per_task"] for r in task["metrics"]["max_rewards"]]
    steps = float("nan")
    if lengths is not None:
        if len(lengths) != len(successes):
            raise ValueError(f"{len(lengths)} episode lengths for {len(successes)} evaluated episodes.")
        won = [n for n, s in zip(lengths, successes, strict=True) if s]
        steps = float(np.mean(won)) if won else float("nan")
    return {
        "pc_success": float(overall["pc_success"]),
        "avg_max_reward": float(overall["avg_max_reward"]),
        "mean_steps_success": steps,
        "episodes": {"success": successes, "max_reward": max_rewards},
    }


def episode_outcomes(results: dict, name: str, condition: str, metric: str) -> np.ndarray:
    """Per-episode outcomes of one policy (n,): ``success`` / ``crushed`` in points of %, ``max_reward`` as is."""
    episodes = results["policies"].get(name, {}).get(condition, {}).get("episodes")
    if episodes is None:
        raise ValueError(
            f"results['policies']['{name}']['{condition}'] has no per-episode outcomes "
            "('episodes'); rerun the benchmark."
        )
    if metric not in episodes:
        raise ValueError(f"unknown metric {metric!r}; expected one of {sorted(episodes)}.")
    scale = 100.0 if metric in ("success", "crushed") else 1.0
    return np.asarray(episodes[metric], dtype=float) * scale


def episode_differences(results: dict, a: str, b: str, condition: str, metric: str) -> np.ndarray:
    """Per-episode m_a − m_b on the same seeds (n,): ``success`` / ``crushed`` in points of %, ``max_reward`` as is."""
    outcomes = [episode_outcomes(results, name, condition, metric) for name in (a, b)]
    if len(outcomes[0]) != len(outcomes[1]):
        raise ValueError(f"'{a}' has {len(outcomes[0])} {condition} episodes, '{b}' has {len(outcomes[1])}.")
    return outcomes[0] - outcomes[1]


def bootstrap_mean(d: np.ndarray, num_resamples: int = 10_000, seed: int = 0) -> dict[str, float]:
    """The mean of per-seed differences ``d`` (n,) with a 95 % bootstrap interval: the 2.5 / 97.5 percentiles of
    the means of ``num_resamples`` resamples of the seeds."""
    resampled = d[np.random.default_rng(seed).integers(0, len(d), (num_resamples, len(d)))].mean(axis=1)  # (R,)
    return {
        "mean": float(d.mean()),
        "ci95_low": float(np.percentile(resampled, 2.5)),
        "ci95_high": float(np.percentile(resampled, 97.5)),
    }


def paired_difference(
    results: dict, a: str, b: str, condition: str, metric: str = "success", num_resamples: int = 10_000, seed: int = 0
) -> dict[str, float]:
    """Mean per-episode difference a − b on the same seeds (``success`` or ``crushed`` in points of %, or
    ``max_reward``),
    with a 95 % paired-bootstrap interval: the seeds are resampled, each keeping both policies' outcomes.

        d_i = m_a(seed_i) − m_b(seed_i),  mean = Σ d_i / n,  CI = 2.5 / 97.5 percentiles of resampled means
    """
    return bootstrap_mean(episode_differences(results, a, b, condition, metric), num_resamples, seed)


def paired_over_trainings(
    results: dict,
    a: list[str],
    b: list[str],
    condition: str,
    metric: str = "success",
    num_resamples: int = 10_000,
    seed: int = 0,
) -> dict:
    """An inference-time option against its base, each of several trainings evaluated both ways on the same
    seeds: ``a[i]`` and ``b[i]`` share training i's weights. The mean per-episode difference over every training
    and seed, with a 95 % bootstrap interval that resamples the seeds within each training (so it holds for
    these trainings, and the spread between trainings cancels in the pairing), plus each training's own mean.

        d_ij = m(a_i, seed_j) − m(b_i, seed_j),  mean = Σ_ij d_ij / (n_trainings · n_seeds)
    """
    if len(a) != len(b) or not a:
        raise ValueError(f"paired_over_trainings needs one base per training, got {a} against {b}.")
    rng = np.random.default_rng(seed)
    per_training, resampled, total = [], np.zeros(num_resamples), 0
    for name_a, name_b in zip(a, b, strict=True):
        d = episode_differences(results, name_a, name_b, condition, metric)  # (n,)
        per_training.append(float(d.mean()))
        resampled += d[rng.integers(0, len(d), (num_resamples, len(d)))].sum(axis=1)  # (R,)
        total += len(d)
    resampled /= total
    return {
        "mean": float(np.mean(per_training)),
        "ci95_low": float(np.percentile(resampled, 2.5)),
        "ci95_high": float(np.percentile(resampled, 97.5)),
        "per_training": per_training,
    }


def options_over_trainings_table(results: dict, replicas: dict[str, list[str]], pairs: list[tuple[str, str]]) -> str:
    """Markdown rows of ``paired_over_trainings`` for (option recipe, base recipe) pairs of ``replicas`` keys whose
    trainings are all in ``results`` (position i of both lists is training i): success, and crushes where the
    results record them. Empty when no pair qualifies."""
    policies = results["policies"]
    pairs = [(a, b) for a, b in pairs if all(n in policies for n in [*replicas.get(a, []), *replicas.get(b, [])])]
    pairs = [(a, b) for a, b in pairs if replicas.get(a)]
    if not pairs:
        return ""
    metrics = [m for m in ("success", "crushed") if m in policies[replicas[pairs[0][0]][0]]["clean"]["episodes"]]
    lines = [
        "| option − base (the same trainings) | condition | "
        + " | ".join(f"{m} points a − b (95 % CI; per training)" for m in metrics)
        + " |",
        "|---|---|" + "---|" * len(metrics),
    ]
    for a, b in pairs:
        for condition in ("clean", "disturbed"):
            cells = []
            for metric in metrics:
                d = paired_over_trainings(results, replicas[a], replicas[b], condition, metric)
                each = ", ".join(f"{x:+.0f}" for x in d["per_training"])
                cells.append(f"{d['mean']:+.1f} ({d['ci95_low']:+.1f} … {d['ci95_high']:+.1f}; {each})")
            lines.append(f"| {a} − {b} ({len(replicas[a])} trainings) | {condition} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparisons_table(results: dict, pairs: list[tuple[str, str, str]]) -> str:
    """Markdown rows of ``paired_difference`` for (a, b, condition) triples whose policies are in ``results``."""
    lines = [
        "| comparison (same seeds) | condition | success a − b (points, 95 % CI) | avg max reward a − b (95 % CI) |",
        "|---|---|---|---|",
    ]
    for a, b, condition in pairs:
        if a not in results["policies"] or b not in results["policies"]:
            continue
        s = paired_difference(results, a, b, condition, "success")
        r = paired_difference(results, a, b, condition, "max_reward")
        lines.append(
            f"| {a} − {b} | {condition} | {s['mean']:+.0f} ({s['ci95_low']:+.0f} … {s['ci95_high']:+.0f}) "
            f"| {r['mean']:+.3f} ({r['ci95_low']:+.3f} … {r['ci95_high']:+.3f}) |"
        )
    return "\n".join(lines)


def replicas_table(results: dict, replicas: dict[str, list[str]]) -> str:
    """Markdown rows of the spread between trainings: per recipe (its policies differ only in the training seed)
    with at least two of them in ``results``, each score's mean and range over those trainings, per condition.
    Empty when no recipe has two trainings in ``results``."""
    metrics = [("pc_success", "success %"), ("avg_max_reward", "avg max reward"), ("pc_crushed", "crushed %")]
    policies = results["policies"]
    present = {recipe: [n for n in names if n in policies] for recipe, names in replicas.items()}
    present = {recipe: names for recipe, names in present.items() if len(names) >= 2}
    if not present:
        return ""
    first = next(iter(present.values()))[0]
    shown = [(key, label) for key, label in metrics if key in policies[first]["clean"]]
    lines = [
        "| recipe (trainings) | condition | " + " | ".join(f"{label} mean (min … max)" for _, label in shown) + " |",
        "|---|---|" + "---|" * len(shown),
    ]
    for recipe, names in present.items():
        for condition in ("clean", "disturbed"):
            cells = []
            for key, _ in shown:
                values = np.array([policies[n][condition][key] for n in names], dtype=float)  # (trainings,)
                digits = 3 if key == "avg_max_reward" else 1
                cells.append(f"{values.mean():.{digits}f} ({values.min():.{digits}f} … {values.max():.{digits}f})")
            lines.append(f"| {recipe} ({', '.join(names)}) | {condition} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


RIDGE_ALPHAS = (0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0)


def _ridge_fit_r2(x: np.ndarray, targets: np.ndarray, fit: np.ndarray, score: np.ndarray, alpha: float) -> float:
    """R² on the ``score`` rows (pooled over the columns) of a ridge fitted on the ``fit`` rows of the
    standardised features ``x`` (N, F + 1, the last column the intercept)."""
    y_mean = targets[fit].mean(0)
    gram = x[fit].T @ x[fit] + alpha * np.eye(x.shape[1])
    weights = np.linalg.solve(gram, x[fit].T @ (targets[fit] - y_mean))  # (F + 1, T)
    residual = targets[score] - y_mean - x[score] @ weights
    return float(1 - (residual**2).sum() / ((targets[score] - y_mean) ** 2).sum())


def ridge_r2(
    features: np.ndarray, targets: np.ndarray, train: np.ndarray, alphas: tuple[float, ...] = RIDGE_ALPHAS
) -> float:
    """Held-out R² of a ridge regression from ``features`` (N, F) to ``targets`` (N, T) fitted on the ``train``
    rows (a linear probe of what the features hold); its strength is chosen among ``alphas`` on the last quarter
    of the training rows (rows in episode order, so the choice is held out by episode too)."""
    mean, std = features[train].mean(0), features[train].std(0) + 1e-6
    x = np.concatenate([(features - mean) / std, np.ones((len(features), 1))], axis=1)  # (N, F + 1)
    rows = np.flatnonzero(train)
    inner = np.zeros(len(x), dtype=bool)
    inner[rows[: int(0.75 * len(rows))]] = True
    held = train & ~inner
    alpha = max(alphas, key=lambda a: _ridge_fit_r2(x, targets, inner, held, a))
    return _ridge_fit_r2(x, targets, train, ~train, alpha)


def student_t_quantile(q: float, df: float) -> float:
    """The ``q`` quantile (0.5 < q < 1) of Student's t with ``df`` > 0 degrees of freedom (``df`` need not be an
    integer: Welch's is not), by bisection on the CDF integrated numerically (no SciPy in LeRobot's install)."""
    if not 0.5 < q < 1 or not df > 0:
        raise ValueError(f"student_t_quantile needs 0.5 < q < 1 and df > 0, got q={q}, df={df}.")
    log_norm = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)

    def cdf(x: float) -> float:  # 0.5 + ∫_0^x pdf, trapezoids on a grid fine enough for 4 digits
        t = np.linspace(0.0, x, 20_001)
        pdf = np.exp(log_norm - (df + 1) / 2 * np.log1p(t**2 / df))
        return 0.5 + float(np.sum((pdf[1:] + pdf[:-1]) / 2) * (t[1] - t[0]))

    low, high = 0.0, 1.0
    while cdf(high) < q:
        high *= 2
    for _ in range(60):
        mid = (low + high) / 2
        low, high = (mid, high) if cdf(mid) < q else (low, mid)
    return (low + high) / 2


def recipe_difference(results: dict, a: list[str], b: list[str], condition: str, key: str) -> dict[str, float]:
    """Difference of two recipes' mean score ``key`` (e.g. ``pc_success``) over their trainings, with Welch's 95 %
    interval: the trainings are the samples, so the spread between trainings (not only the evaluation seeds'
    noise) sets the width. Needs at least two trainings of each recipe.

        Δ = mean(a) − mean(b),  se = sqrt(s_a²/n_a + s_b²/n_b),
        df = se⁴ / ((s_a²/n_a)²/(n_a − 1) + (s_b²/n_b)²/(n_b − 1)),  CI = Δ ± t_{0.975, df} · se
    """
    values = []
    for names in (a, b):
        if len(names) < 2:
            raise ValueError(f"recipe_difference needs two or more trainings of each recipe, got {names}.")
        values.append(np.array([results["policies"][n][condition][key] for n in names], dtype=float))  # (n,)
    var = [v.var(ddof=1) / len(v) for v in values]  # squared standard error of each mean
    diff, se = values[0].mean() - values[1].mean(), math.sqrt(var[0] + var[1])
    if se == 0:
        return {"mean": float(diff), "ci95_low": float(diff), "ci95_high": float(diff), "df": math.inf}
    df = se**4 / sum(v**2 / (len(x) - 1) for v, x in zip(var, values, strict=True))
    half = student_t_quantile(0.975, df) * se
    return {"mean": float(diff), "ci95_low": float(diff - half), "ci95_high": float(diff + half), "df": float(df)}


def _recipe_pairs_table(
    results: dict,
    replicas: dict[str, list[str]],
    pairs: list[tuple[str, str]],
    title: str,
    interval: str,
    metrics: list[tuple[str, str]],
    difference: Callable[[dict, list[str], list[str], str, str], dict[str, float]],
) -> str:
    """Markdown rows of ``difference(results, trainings a, trainings b, condition, key)`` for the (recipe a,
    recipe b) pairs with two or more trainings of each in ``results``, per condition, for the (key, label)
    ``metrics`` the first recipe's clean entry or its episodes record. Empty when no pair qualifies."""
    policies = results["policies"]
    present = {recipe: [n for n in names if n in policies] for recipe, names in replicas.items()}
    pairs = [(a, b) for a, b in pairs if len(present.get(a, [])) >= 2 and len(present.get(b, [])) >= 2]
    if not pairs:
        return ""
    clean = policies[present[pairs[0][0]][0]]["clean"]
    shown = [(key, label) for key, label in metrics if key in clean or key in clean.get("episodes", {})]
    lines = [
        f"| {title} | condition | " + " | ".join(f"{label} a − b ({interval})" for _, label in shown) + " |",
        "|---|---|" + "---|" * len(shown),
    ]
    for a, b in pairs:
        for condition in ("clean", "disturbed"):
            cells = []
            for key, _ in shown:
                d = difference(results, present[a], present[b], condition, key)
                digits = 3 if "reward" in key else 1
                cells.append(f"{d['mean']:+.{digits}f} ({d['ci95_low']:+.{digits}f} … {d['ci95_high']:+.{digits}f})")
            trainings = f"{len(present[a])} vs {len(present[b])}"
            lines.append(f"| {a} − {b} ({trainings}) | {condition} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def recipe_comparisons_table(results: dict, replicas: dict[str, list[str]], pairs: list[tuple[str, str]]) -> str:
    """Markdown rows of ``recipe_difference`` for (recipe a, recipe b) pairs with two or more trainings of each in
    ``results``: success, avg max reward, and crushes where the results record them, per condition. Empty when no
    pair qualifies."""
    metrics = [("pc_success", "success points"), ("avg_max_reward", "avg max reward"), ("pc_crushed", "crushed points")]
    title, interval = "recipes (trainings)", "Welch 95 % CI over trainings"
    return _recipe_pairs_table(results, replicas, pairs, title, interval, metrics, recipe_difference)


def recipe_paired_over_seeds(
    results: dict,
    a: list[str],
    b: list[str],
    condition: str,
    metric: str = "success",
    num_resamples: int = 10_000,
    seed: int = 0,
) -> dict[str, float]:
    """Two recipes on the same seeds, each seed's outcome averaged over the recipe's trainings first: the mean
    per-seed difference with a 95 % paired-bootstrap interval over the seeds. The interval holds for these
    trainings (the spread between trainings is not in it: ``recipe_difference`` carries that); it is the
    pooled form of ``paired_difference`` for recipes with several trainings each.

        d_j = (1/|a|) Σ_i m(a_i, seed_j) − (1/|b|) Σ_k m(b_k, seed_j),  mean = Σ_j d_j / n
    """
    if not a or not b:
        raise ValueError(f"recipe_paired_over_seeds needs one or more trainings of each recipe, got {a} against {b}.")
    per_seed = []  # each recipe's per-seed mean over its trainings
    for names in (a, b):
        outcomes = [episode_outcomes(results, n, condition, metric) for n in names]  # each (n,)
        if len({len(o) for o in outcomes}) > 1:
            raise ValueError(f"the trainings {names} have {[len(o) for o in outcomes]} {condition} episodes.")
        per_seed.append(np.mean(outcomes, axis=0))  # (n,)
    if len(per_seed[0]) != len(per_seed[1]):
        raise ValueError(f"{a} have {len(per_seed[0])} {condition} episodes, {b} have {len(per_seed[1])}.")
    return bootstrap_mean(per_seed[0] - per_seed[1], num_resamples, seed)


def recipes_paired_over_seeds_table(results: dict, replicas: dict[str, list[str]], pairs: list[tuple[str, str]]) -> str:
    """Markdown rows of ``recipe_paired_over_seeds`` for the (recipe a, recipe b) pairs that
    ``recipe_comparisons_table`` shows (two or more trainings of each in ``results``): success, avg max reward, and
    crushes where the results record them, per condition. Empty when no pair qualifies."""
    metrics = [("success", "success points"), ("max_reward", "avg max reward"), ("crushed", "crushed points")]
    title, interval = "recipes (trainings), per seed averaged over trainings", "95 % CI over seeds"
    return _recipe_pairs_table(results, replicas, pairs, title, interval, metrics, recipe_paired_over_seeds)


def train_samples_per_s(train_log: str) -> float:
    """Mean of the ``smp/s:`` figures lerobot-train logged (data loading included), first one skipped."""
    values = [float(v) for v in re.findall(r"smp/s:([0-9.]+)", train_log)]
    if not values:
        raise ValueError("No 'smp/s:' figure in the lerobot-train log.")
    values = values[1:] or values
    return float(np.mean(values))


# ---- results schema -----------------------------------------------------------------------------------------
def validate_results(results: dict) -> None:
    """Raise ValueError naming the first missing or mistyped entry of a benchmark results dict."""
    for key, kind in (
        ("command", str),
        ("machine", str),
        ("date", str),
        ("dataset", dict),
        ("budget", dict),
        ("policies", dict),
    ):
        if not isinstance(results.get(key), kind):
            raise ValueError(f"results['{key}'] must be a {kind.__name__}, got {type(results.get(key)).__name__}.")
    if not results["policies"]:
        raise ValueError("results['policies'] is empty.")
    for name, entry in results["policies"].items():
        for condition in ("clean", "disturbed"):
            scores = entry.get(condition)
            if not isinstance(scores, dict):
                raise ValueError(f"results['policies']['{name}']['{condition}'] is missing.")
            for key in SCORE_KEYS:
                if not isinstance(scores.get(key), float):
                    raise ValueError(f"results['policies']['{name}']['{condition}']['{key}'] must be a float.")
        latency = entry.get("latency_ms")
        if not isinstance(latency, dict) or any(not isinstance(latency.get(k), float) for k in LATENCY_KEYS):
            raise ValueError(f"results['policies']['{name}']['latency_ms'] needs float {LATENCY_KEYS}.")
        if not isinstance(entry.get("train_samples_per_s"), float):
            raise ValueError(f"results['policies']['{name}']['train_samples_per_s'] must be a float.")


def markdown_table(results: dict) -> str:
    """The scores table; extra per-episode rates every policy has (``pc_<metric>``, e.g. ``pc_crushed``) get a
    column per condition after the success columns."""

    def fmt(x, digits=1):
        return "–" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{digits}f}"

    entries = list(results["policies"].values())
    extra = sorted(k for k in entries[0]["clean"] if k.startswith("pc_") and k != "pc_success"
                   and all(k in e["clean"] and k in e["disturbed"] for e in entries))  # fmt: skip
    extra_heads = "".join(f" clean {k[3:]} % | disturbed {k[3:]} % |" for k in extra)
    lines = [
        "| policy | clean success % | clean avg max reward | clean steps to success | disturbed success % "
        f"| disturbed avg max reward |{extra_heads} tick latency mean / p99 / max (ms) | train samples/s |",
        "|---|---|---|---|---|---|" + "---|---|" * len(extra) + "---|---|",
    ]
    for name, e in results["policies"].items():
        c, d, lat = e["clean"], e["disturbed"], e["latency_ms"]
        extra_cells = "".join(f" {fmt(c[k])} | {fmt(d[k])} |" for k in extra)
        lines.append(
            f"| {name} | {fmt(c['pc_success'])} | {fmt(c['avg_max_reward'], 3)} | {fmt(c['mean_steps_success'])} "
            f"| {fmt(d['pc_success'])} | {fmt(d['avg_max_reward'], 3)} |{extra_cells}"
            f" {fmt(lat['mean'], 2)} / {fmt(lat['p99'], 2)} / {fmt(lat['max'], 2)} "
            f"| {fmt(e['train_samples_per_s'], 0)} |"
        )
    if all("encoder_mean" in e["latency_ms"] for e in entries):
        lines += [
            "",
            "| policy | observation encoder ms per tick, mean / p99 | rest of the tick ms, mean / p99 |",
            "|---|---|---|",
        ]
        for name, e in results["policies"].items():
            lat = e["latency_ms"]
            lines.append(
                f"| {name} | {fmt(lat['encoder_mean'], 2)} / {fmt(lat['encoder_p99'], 2)} "
                f"| {fmt(lat['rest_mean'], 2)} / {fmt(lat['rest_p99'], 2)} |"
            )
    return "\n".join(lines)


def write_results(results: dict, path: Path, extra_markdown: str = "") -> None:
    """``path`` (JSON) and its ``.md`` twin: the scores table, then ``extra_markdown`` (e.g. comparisons)."""
    validate_results(results)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1, allow_nan=True))
    extra = f"\n{extra_markdown}\n" if extra_markdown else ""
    path.with_suffix(".md").write_text(markdown_table(results) + "\n" + extra)
