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
