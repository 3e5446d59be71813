"""Registry of demonstration tasks: what ``lerobot-tdp-collect --task=NAME`` can record."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EpisodeRecord:
    """One expert attempt: its seed, outcome, and the (observation, action) frames in dataset keys."""

    seed: int
    success: bool
    length: int
    frames: list[dict[str, np.ndarray]] = field(default_factory=list, repr=False)
    perturbed_ticks: int = 0
    driven_by_policy: bool = False  # DAgger: a policy's actions were executed, the expert's recorded
    disturbed_ticks: int = 0  # ticks the env's disturbance acted (its info["disturbed"]; tasks that have one)


@dataclass(frozen=True)
class Perturbation:
    """Recovery demonstrations (DART-style): at every tick, with probability ``prob``, a burst of
    ``ticks[0]``…``ticks[1]`` ticks starts during which the *executed* command is the expert's with one seeded
    offset applied (its size: the task's perturbation scale × ``scale``); the recorded action is always the
    expert's own, so the data shows how to correct the states a policy drifts into. ``scale=0``: none."""

    scale: float = 0.0
    prob: float = 0.05
    ticks: tuple[int, int] = (3, 10)
    dims: tuple[int, ...] | None = None  # action dimensions a burst may change (None: all the task perturbs)

    def __post_init__(self):
        if self.scale < 0:
            raise ValueError(f"perturbation scale must be >= 0, got {self.scale}.")
        if not 0.0 <= self.prob <= 1.0:
            raise ValueError(f"perturbation prob must be in [0, 1], got {self.prob}.")
        if len(self.ticks) != 2 or not 1 <= self.ticks[0] <= self.ticks[1]:
            raise ValueError(f"perturbation ticks must be (min, max) with 1 <= min <= max, got {self.ticks}.")
        if self.dims is not None and (not self.dims or any(d < 0 for d in self.dims)):
            raise ValueError(f"perturbation dims must be None or non-negative action indices, got {self.dims}.")

    @property
    def enabled(self) -> bool:
        return self.scale > 0 and self.prob > 0


class PerturbationBursts:
    """Executed command of each tick under a ``Perturbation``: ``sample_offset(rng, scale)`` returns the function
    one burst applies to the expert's action. Seeded, so an episode is reproducible."""

    def __init__(self, spec: Perturbation, sample_offset, seed: int):
        self.spec, self.sample_offset = spec, sample_offset
        self.rng = np.random.default_rng([seed, 0x9E37])  # independent of the env's and the expert's streams
        self.remaining, self.apply, self.perturbed_ticks = 0, None, 0

    def __call__(self, action: np.ndarray) -> np.ndarray:
        if self.remaining == 0 and self.rng.random() < self.spec.prob:
            self.remaining = int(self.rng.integers(self.spec.ticks[0], self.spec.ticks[1] + 1))
            self.apply = self.sample_offset(self.rng, self.spec.scale)
        if self.remaining == 0:
            return action
        self.remaining -= 1
        self.perturbed_ticks += 1
        perturbed = np.asarray(self.apply(action), dtype=action.dtype)
        if self.spec.dims is None:
            return perturbed
        if max(self.spec.dims) >= action.shape[-1]:
            raise ValueError(f"perturbation dims {self.spec.dims} exceed the action's {action.shape[-1]} dimensions.")
        executed = action.copy()
        executed[list(self.spec.dims)] = perturbed[list(self.spec.dims)]
        return executed


class Task:
    """A demonstration task: its env's dataset schema per observation variant, and one expert episode per seed.
    Subclasses set the class attributes and implement ``features`` and ``run_expert_episode``."""

    name: str
    fps: int
    description: str
    obs_types: tuple[str, ...]
    # The expert's tunable parameters and their defaults (``lerobot-tdp-collect --expert_options``).
    expert_defaults: dict[str, float] = {}
    # Whether its expert can label states a policy drove to (``lerobot-tdp-collect --dagger_policy_path``).
    supports_dagger: bool = False

    def expert_parameters(self, options: dict[str, float] | None = None) -> dict[str, float]:
        """The expert's parameters: the defaults with ``options`` applied; an unknown name is an error."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(self.expert_defaults))
        if unknown:
            accepted = sorted(self.expert_defaults) or "none"
            raise ValueError(
                f"--expert_options {unknown} are not options of the {self.name} expert (accepted: {accepted})."
            )
        return {**self.expert_defaults, **{k: float(v) for k, v in options.items()}}

    def check_obs_type(self, obs_type: str) -> None:
        if obs_type not in self.obs_types:
            raise ValueError(
                f"--obs_type={obs_type!r} is not available for {self.name}; choose one of {self.obs_types}."
            )

    def features(self, obs_type: str) -> dict:
        raise NotImplementedError

    def run_expert_episode(
        self,
        obs_type: str,
        seed: int,
        max_steps: int,
        perturbation: Perturbation | None = None,
        expert_options: dict[str, float] | None = None,
        ticks_after_success: int = 0,
        driver=None,
        disturbance: bool = False,
    ) -> EpisodeRecord:
        """``driver`` (DAgger, tasks with ``supports_dagger``): a ``PolicyDriver`` whose actions are executed
        while the expert, following the command the policy reached, labels every tick. ``disturbance``: the
        episode runs in the env with its disturbance on (tasks with ``supports_dagger``)."""
        raise NotImplementedError


def record_expert_episode(
    env,
    act,
    to_frame,
    seed: int,
    max_steps: int,
    perturb: PerturbationBursts | None = None,
    ticks_after_success: int = 0,
    drive=None,
) -> EpisodeRecord:
    """Run ``act()`` (the expert's next action) on ``env`` from ``reset(seed=seed)`` until termination or
    ``max_steps``, recording ``to_frame(obs)`` plus the expert's action of every tick; ``perturb`` (optional)
    turns that action into the one executed, or ``drive`` (optional, DAgger: ``drive(frame) → action``, a
    policy) executes its own action for the frame instead while the expert's stays the label. With
    ``ticks_after_success`` > 0 a successful episode goes on being recorded for up to that many ticks past its
    first success (``max_steps`` included), for as long as the env still reports success; the tick that loses it
    is not kept. Closes ``env``."""
    if perturb is not None and drive is not None:
        raise ValueError("an episode is either perturbed or driven by a policy, not both.")

    def executed(frame: dict, action: np.ndarray) -> np.ndarray:
        if drive is not None:
            return drive(frame)
        return perturb(action) if perturb is not None else action

    obs, _ = env.reset(seed=seed)
    frames, success, disturbed_ticks = [], False, 0
    for _ in range(max_steps):
        action = act()
        frame = to_frame(obs)
        frames.append({**frame, "action": action})
        obs, _, terminated, truncated, info = env.step(executed(frame, action))
        success = bool(info["is_success"])
        disturbed_ticks += bool(info.get("disturbed", False))
        if terminated or truncated:
            break
    if success:
        for _ in range(min(ticks_after_success, max_steps - len(frames))):
            action = act()
            frame = to_frame(obs)
            obs, _, _, truncated, info = env.step(executed(frame, action))
            if not info["is_success"]:
                break
            frames.append({**frame, "action": action})
            if truncated:
                break
    env.close()
    return EpisodeRecord(
        seed=seed,
        success=success,
        length=len(frames),
        frames=frames,
        perturbed_ticks=perturb.perturbed_ticks if perturb is not None else 0,
        driven_by_policy=drive is not None,
        disturbed_ticks=disturbed_ticks,
    )


@dataclass(frozen=True)
class TaskEntry:
    """Where a task lives and the optional simulators it needs (each named by its extra when missing)."""

    module: str  # in lerobot_tdp.envs
    cls: str
    requires: tuple[str, ...]


TASKS = {
    "pusht": TaskEntry("pusht", "PushTTask", ("gym_pusht", "pymunk", "shapely")),
    "tactile_grasp": TaskEntry("tactile_grasp", "TactileGraspTask", ("mujoco",)),
    "fetch_pick_place": TaskEntry("fetch_pick_place", "FetchPickPlaceTask", ("gymnasium_robotics",)),
    "shadow_hand_touch": TaskEntry("shadow_hand_touch", "ShadowHandTouchTask", ("gymnasium_robotics",)),
}


def get_task(name: str) -> Task:
    """The task ``name``, after checking that its simulators are installed (an ImportError names the extra)."""
    import importlib

    from ..extras import require

    if name not in TASKS:
        raise ValueError(f"Unknown task {name!r}; choose one of {sorted(TASKS)}.")
    entry = TASKS[name]
    for module in entry.requires:
        require(module, f"The {name} task (env and expert)")
    return getattr(importlib.import_module(f"{__package__}.{entry.module}"), entry.cls)()
