"""Registry of demonstration tasks: what ``lerobot-tdp-collect --task=NAME`` can record."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class EpisodeRecord:
    """One expert attempt: its seed, outcome, and the (observation, action) frames in dataset keys."""

    seed: int
    success: bool
    length: int
    frames: list[dict[str, np.ndarray]] = field(default_factory=list, repr=False)


class Task(Protocol):
    name: str
    fps: int
    description: str
    obs_types: tuple[str, ...]

    def features(self, obs_type: str) -> dict: ...

    def run_expert_episode(self, obs_type: str, seed: int, max_steps: int) -> EpisodeRecord: ...

    def check_obs_type(self, obs_type: str) -> None: ...


def record_expert_episode(env, act, to_frame, seed: int, max_steps: int) -> EpisodeRecord:
    """Run ``act()`` (the expert's next action) on ``env`` from ``reset(seed=seed)`` until termination or
    ``max_steps``, recording ``to_frame(obs)`` plus the action of every tick; closes ``env``."""
    obs, _ = env.reset(seed=seed)
    frames, success = [], False
    for _ in range(max_steps):
        action = act()
        frames.append({**to_frame(obs), "action": action})
        obs, _, terminated, truncated, info = env.step(action)
        success = bool(info["is_success"])
        if terminated or truncated:
            break
    env.close()
    return EpisodeRecord(seed=seed, success=success, length=len(frames), frames=frames)


def _pusht() -> Task:
    from .pusht import PushTTask

    return PushTTask()


def _tactile_grasp() -> Task:
    from .tactile_grasp import TactileGraspTask

    return TactileGraspTask()


TASKS = {"pusht": _pusht, "tactile_grasp": _tactile_grasp}


def get_task(name: str) -> Task:
    if name not in TASKS:
        raise ValueError(f"Unknown task {name!r}; choose one of {sorted(TASKS)}.")
    return TASKS[name]()
