"""``lerobot-tdp-collect``: record expert demonstrations into a finalised LeRobotDataset.

    lerobot-tdp-collect --task=pusht --obs_type=state --num_episodes=100 --seed=0 --root=data/pusht_state

Attempt i runs seed ``seed + i``. Attempts are run by ``num_workers`` processes but consumed in seed order,
so the dataset depends only on ``--seed`` and ``--num_episodes``. Failed attempts are recorded in
``meta/collection.json`` and skipped unless ``--keep_failed=true``. The dataset is written to a sibling
staging folder and moved to ``--root`` only once finalised: an interrupted run leaves nothing at
``--root``.

DAgger (``lerobot_tdp.dagger``): with ``--dagger_policy_path`` a trained policy drives the last
``--dagger_episodes`` episodes, on the seeds after the expert's own, while the expert labels every tick:

    lerobot-tdp-collect --task=tactile_grasp --num_episodes=600 --dagger_episodes=300 \
        --dagger_policy_path=outputs/train/tdp/checkpoints/last/pretrained_model --root=data/tactile_dagger

``--dagger_disturbance=true`` runs those episodes under the task's disturbance (the expert's own stay clean).
"""

from __future__ import annotations

import json
import logging
import multiprocessing as mp
import shutil
import sys
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path

import draccus
import numpy as np
from tqdm import tqdm

from .envs.tasks import TASKS, EpisodeRecord, Perturbation, Task, get_task

COLLECTION_FILE = "meta/collection.json"


@dataclass
class CollectConfig:
    # Which task and expert: one of the registered tasks (see lerobot_tdp.envs.tasks.TASKS).
    task: str = "pusht"
    # Observation variant of the task, e.g. "state" or "image" for Push-T.
    obs_type: str = "state"
    # Number of episodes to save (failed attempts do not count unless keep_failed).
    num_episodes: int = 100
    # Seed of the first attempt; attempt i uses seed + i.
    seed: int = 0
    # Output folder of the LeRobotDataset; must not exist unless overwrite=true.
    root: Path | None = None
    # repo_id written into the dataset's metadata (nothing is uploaded).
    repo_id: str | None = None
    # Worker processes running attempts in parallel.
    num_workers: int = 2
    # Save failed attempts too (they are always listed in meta/collection.json).
    keep_failed: bool = False
    # Replace an existing root.
    overwrite: bool = False
    # Give up after this many attempts (default: 2 × num_episodes + 20).
    max_attempts: int | None = None
    # Store camera frames as videos (smaller) instead of PNG images (faster to load).
    use_videos: bool = False
    # Step limit of one attempt; an attempt that has not succeeded by then fails (Push-T's is 300).
    max_episode_steps: int = 300
    # Recovery demonstrations (DART-style): size of the seeded perturbations added to the *executed* command,
    # in units of the task's perturbation scale (Push-T: 20 px pusher offset; tactile grasp: 3 / 3 / 2 mm hand
    # offset and a 15 % log-normal squeeze factor); 0 = none. The recorded action stays the expert's own.
    perturb_scale: float = 0.0
    # Probability per tick that a perturbation burst starts, and the burst length range (ticks).
    perturb_prob: float = 0.05
    perturb_ticks: tuple[int, int] = (3, 10)
    # Which action dimensions a burst changes (default: every dimension the task perturbs), e.g. [0,1,2] for the
    # tactile grasp's hand only.
    perturb_dims: list[int] | None = None
    # Ticks a successful attempt goes on being recorded past its first success, the expert still acting (while
    # the env still reports success): demonstrations of the states just beyond the goal, where a learned policy
    # that reaches it later or higher than the expert arrives (tactile grasp: the hand above the lift the expert
    # stops at). Counted inside max_episode_steps; 0 = stop at success.
    record_after_success: int = 0
    # The expert's tunable parameters, as JSON, e.g. '{"slip_gain": 0.05}' for the tactile grasp's first expert
    # version; unknown names are an error. The parameters used (defaults included) go into meta/collection.json.
    expert_options: dict[str, float] | None = None
    # DAgger (Ross et al. 2011): a trained checkpoint (a `pretrained_model` folder) whose actions are executed in
    # the last `dagger_episodes` of the num_episodes, on the seeds after the expert's own episodes, while the
    # expert labels every tick with the action it would take from the state the policy reached. Those episodes
    # are saved whatever their outcome: their failures are the states a policy needs labels for. The checkpoint's
    # weights digest goes into meta/collection.json. Tasks whose expert supports it: the tactile grasp.
    dagger_policy_path: Path | None = None
    # How many of the num_episodes the policy drives (default with a policy path: all of them).
    dagger_episodes: int | None = None
    # Overrides of the checkpoint's config for those episodes, as lerobot-eval takes them, e.g.
    # '["--policy.boundary_init=warm_start"]'.
    dagger_policy_overrides: list[str] | None = None
    # Run the policy's episodes with the task's disturbance on (tactile grasp: the pull once the box rises), so
    # the labels cover the states the policy reaches under it; the expert's own episodes stay undisturbed.
    dagger_disturbance: bool = False

    def __post_init__(self):
        if self.task not in TASKS:
            raise ValueError(f"Unknown --task={self.task!r}; choose one of {sorted(TASKS)}.")
        if self.root is None:
            raise ValueError("--root is required: the folder the dataset is written to.")
        self.root = Path(self.root)
        if self.num_episodes < 1:
            raise ValueError(f"--num_episodes must be >= 1, got {self.num_episodes}.")
        if self.num_workers < 1:
            raise ValueError(f"--num_workers must be >= 1, got {self.num_workers}.")
        if self.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {self.seed}.")
        if self.max_episode_steps < 1:
            raise ValueError(f"--max_episode_steps must be >= 1, got {self.max_episode_steps}.")
        if self.record_after_success < 0:
            raise ValueError(f"--record_after_success must be >= 0 ticks, got {self.record_after_success}.")
        if self.max_attempts is None:
            self.max_attempts = 2 * self.num_episodes + 20
        if self.max_attempts < self.num_episodes:
            raise ValueError(f"--max_attempts={self.max_attempts} is below --num_episodes={self.num_episodes}.")
        get_task(self.task).check_obs_type(self.obs_type)
        self._check_dagger()
        self.expert  # validates the expert options  # noqa: B018
        self.perturbation  # validates the perturbation fields  # noqa: B018

    def _check_dagger(self) -> None:
        if self.dagger_policy_path is None:
            if self.dagger_episodes or self.dagger_policy_overrides or self.dagger_disturbance:
                raise ValueError(
                    "--dagger_episodes, --dagger_policy_overrides and --dagger_disturbance need --dagger_policy_path."
                )
            return
        if not get_task(self.task).supports_dagger:
            raise ValueError(f"--dagger_policy_path: the {self.task} expert cannot label states a policy drove to.")
        self.dagger_policy_path = Path(self.dagger_policy_path)
        if not (self.dagger_policy_path / "config.json").is_file():
            raise ValueError(f"--dagger_policy_path={self.dagger_policy_path} is not a checkpoint (no config.json); "
                             "pass a trained policy's pretrained_model folder.")  # fmt: skip
        if self.dagger_episodes is None:
            self.dagger_episodes = self.num_episodes
        if not 1 <= self.dagger_episodes <= self.num_episodes:
            raise ValueError(
                f"--dagger_episodes must be in [1, --num_episodes={self.num_episodes}], got {self.dagger_episodes}."
            )
        if self.perturbation.enabled:
            raise ValueError("--perturb_scale and --dagger_policy_path do not combine: an executed action is either "
                             "the expert's perturbed or the policy's.")  # fmt: skip

    @property
    def expert_episodes(self) -> int:
        """Episodes the expert drives itself, before those the policy drives."""
        return self.num_episodes - (self.dagger_episodes or 0)

    @property
    def dagger(self) -> dict | None:
        """What meta/collection.json records of the DAgger episodes (None without)."""
        if self.dagger_policy_path is None:
            return None
        from .dagger import LABELS_VERSION, weights_sha256

        return {
            "labels_version": LABELS_VERSION,
            "policy_path": str(self.dagger_policy_path),
            "weights_sha256": weights_sha256(self.dagger_policy_path),
            "episodes": self.dagger_episodes,
            "overrides": list(self.dagger_policy_overrides or []),
            # only when on, so that collections recorded before the option still match their flags
            **({"disturbance": True} if self.dagger_disturbance else {}),
        }

    @property
    def expert(self) -> dict[str, float]:
        """The expert's parameters: its defaults with ``expert_options`` applied."""
        return get_task(self.task).expert_parameters(self.expert_options)

    def settings(self) -> dict:
        """What made a collection, as ``meta/collection.json`` records it (JSON types): task, observation type,
        first seed, perturbation and the expert's parameters (defaults included)."""
        return {
            "task": self.task,
            "obs_type": self.obs_type,
            "seed": self.seed,
            "perturbation": json.loads(json.dumps(asdict(self.perturbation))),
            "expert": self.expert,
            "record_after_success": self.record_after_success,
            "dagger": self.dagger,
        }

    @property
    def perturbation(self) -> Perturbation:
        dims = tuple(self.perturb_dims) if self.perturb_dims is not None else None
        return Perturbation(
            scale=self.perturb_scale, prob=self.perturb_prob, ticks=tuple(self.perturb_ticks), dims=dims
        )


def _run_attempt(args: tuple) -> EpisodeRecord:
    task_name, obs_type, seed, max_steps, perturbation, expert, after_success, dagger = args
    driver = {}
    if dagger is not None:  # (policy path, overrides, disturbance)
        from .dagger import policy_driver

        path, overrides, disturbance = dagger
        driver = {"driver": policy_driver(path, overrides), **({"disturbance": True} if disturbance else {})}
    return get_task(task_name).run_expert_episode(
        obs_type, seed, max_steps, perturbation, expert, after_success, **driver
    )


def _attempt_args(cfg: CollectConfig, seed: int, expert: dict, driven: bool) -> tuple:
    dagger = (
        (str(cfg.dagger_policy_path), tuple(cfg.dagger_policy_overrides or ()), cfg.dagger_disturbance)
        if driven
        else None
    )
    perturbation = None if driven else cfg.perturbation
    return (cfg.task, cfg.obs_type, seed, cfg.max_episode_steps, perturbation, expert, cfg.record_after_success, dagger)


def attempts_in_seed_order(cfg: CollectConfig, first_seed: int | None = None, driven: bool = False):
    """Yield EpisodeRecords for seeds first_seed (default ``cfg.seed``), +1, ... in order, computed by
    ``num_workers`` processes; ``driven``: by the DAgger policy, the expert labelling."""
    first_seed = cfg.seed if first_seed is None else first_seed
    seeds = iter(range(first_seed, cfg.seed + cfg.max_attempts))
    expert = cfg.expert
    if cfg.num_workers == 1:
        for seed in seeds:
            yield _run_attempt(_attempt_args(cfg, seed, expert, driven))
        return
    ctx = mp.get_context("spawn")  # a fresh interpreter per worker: no inherited simulator or torch state
    with ctx.Pool(cfg.num_workers) as pool:
        pending: deque = deque()

        def submit():
            seed = next(seeds, None)
            if seed is not None:
                pending.append(pool.apply_async(_run_attempt, (_attempt_args(cfg, seed, expert, driven),)))

        for _ in range(2 * cfg.num_workers):
            submit()
        while pending:
            record = pending.popleft().get()
            submit()
            yield record


def _driven(record: EpisodeRecord) -> dict:
    return {"driven_by_policy": True} if record.driven_by_policy else {}


def collect(cfg: CollectConfig) -> Path:
    from lerobot.datasets import LeRobotDataset

    task: Task = get_task(cfg.task)
    root = cfg.root
    if root.exists() and not cfg.overwrite:
        raise FileExistsError(f"--root={root} already exists; pass --overwrite=true to replace it.")
    staging = root.with_name(root.name + ".partial")
    if staging.exists():
        shutil.rmtree(staging)
    root.parent.mkdir(parents=True, exist_ok=True)
    repo_id = cfg.repo_id or f"local/{task.name}_{cfg.obs_type}"
    dataset = LeRobotDataset.create(
        repo_id, fps=task.fps, features=task.features(cfg.obs_type), root=staging, use_videos=cfg.use_videos
    )
    log: list[dict] = []
    saved = 0
    bar = tqdm(total=cfg.num_episodes, desc=f"collect {task.name}/{cfg.obs_type}", unit="ep")

    def consume(records, wanted: int) -> None:
        nonlocal saved
        for record in records:
            keep = record.success or cfg.keep_failed or record.driven_by_policy
            entry = {"seed": record.seed, "success": record.success, "saved": keep, "length": record.length}
            log.append({**entry, "perturbed_ticks": record.perturbed_ticks, **_driven(record)})
            if record.disturbed_ticks:
                log[-1]["disturbed_ticks"] = record.disturbed_ticks
            if keep:
                for frame in record.frames:
                    dataset.add_frame({**frame, "task": task.description})
                dataset.save_episode()
                saved += 1
                bar.update(1)
            bar.set_postfix(success=f"{np.mean([e['success'] for e in log]):.0%}", attempts=len(log))
            if saved == wanted:
                return

    try:
        if cfg.expert_episodes:
            consume(attempts_in_seed_order(cfg), cfg.expert_episodes)
        if cfg.dagger_episodes and saved == cfg.expert_episodes:  # the policy's episodes on the seeds that follow
            first = log[-1]["seed"] + 1 if log else cfg.seed
            consume(attempts_in_seed_order(cfg, first_seed=first, driven=True), cfg.num_episodes)
        dataset.finalize()
    except BaseException:
        bar.close()
        shutil.rmtree(staging, ignore_errors=True)
        print(
            f"Collection stopped after {len(log)} attempts ({saved} saved); nothing was written to {root}.",
            file=sys.stderr,
        )
        raise
    bar.close()
    if saved < cfg.num_episodes:
        shutil.rmtree(staging, ignore_errors=True)
        raise RuntimeError(
            f"Only {saved} of {cfg.num_episodes} episodes succeeded in --max_attempts={cfg.max_attempts} attempts; "
            f"nothing was written to {root}."
        )
    summary = {**cfg.settings(), "attempts": len(log), "episodes": log}
    (staging / COLLECTION_FILE).write_text(json.dumps(summary, indent=1))
    if root.exists():
        shutil.rmtree(root)
    staging.rename(root)
    return root


def parse_args(argv: list[str] | None = None) -> CollectConfig:
    """``--key=value`` flags → CollectConfig; invalid values raise the ValueError that names them."""
    try:
        return draccus.parse(CollectConfig, args=argv)
    except draccus.utils.ParsingError as e:
        if isinstance(e.__cause__, ValueError):
            raise e.__cause__ from None
        raise


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO)
    cfg = parse_args(argv)
    root = collect(cfg)
    summary = json.loads((root / COLLECTION_FILE).read_text())
    own = [e for e in summary["episodes"] if not e.get("driven_by_policy")]
    driven = [e for e in summary["episodes"] if e.get("driven_by_policy")]
    lengths = [e["length"] for e in summary["episodes"] if e["saved"]]
    pulled = sum(1 for e in driven if e.get("disturbed_ticks"))
    print(
        f"Saved {len(lengths)} episodes ({sum(lengths)} frames, mean length {np.mean(lengths):.1f}) to {root}; "
        f"expert success {sum(e['success'] for e in own)}/{len(own)} attempts"
        + (f"; the DAgger policy's {sum(e['success'] for e in driven)}/{len(driven)}" if driven else "")
        + (f", {pulled} of them disturbed." if (summary["dagger"] or {}).get("disturbance") else ".")
    )


def cli() -> None:
    """Console entry point: usage errors print one line and exit with status 2."""
    try:
        main()
    except (ValueError, FileExistsError, ImportError) as e:
        print(f"lerobot-tdp-collect: error: {e}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    cli()
