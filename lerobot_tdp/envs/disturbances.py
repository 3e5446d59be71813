"""Disturbances that test reactivity: random kicks to the Push-T block (displacement + rotation) at random
ticks, seeded so that every policy meets the same kicks on the same seeds."""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

# Block poses are kept where gym-pusht's own resets put the block.
BLOCK_XY_RANGE = (100.0, 400.0)


@dataclass
class KickSchedule:
    """How the block is kicked in one episode."""

    num_kicks: int = 2
    first_step: int = 20  # kicks happen at distinct ticks drawn uniformly in [first_step, last_step]
    last_step: int = 150
    min_displacement: float = 20.0  # px, magnitude drawn uniformly in [min, max], random direction
    max_displacement: float = 50.0
    max_rotation: float = 0.6  # rad, drawn uniformly in [-max, max]

    def __post_init__(self):
        if self.num_kicks < 0:
            raise ValueError(f"num_kicks must be >= 0, got {self.num_kicks}.")
        if not 0 <= self.first_step <= self.last_step:
            raise ValueError(f"Need 0 <= first_step <= last_step, got {self.first_step}, {self.last_step}.")
        if self.num_kicks > self.last_step - self.first_step + 1:
            raise ValueError(f"num_kicks={self.num_kicks} does not fit in steps [{self.first_step}, {self.last_step}].")
        if not 0 <= self.min_displacement <= self.max_displacement:
            raise ValueError(
                f"Need 0 <= min_displacement <= max_displacement, got {self.min_displacement}, {self.max_displacement}."
            )
        if self.max_rotation < 0:
            raise ValueError(f"max_rotation must be >= 0, got {self.max_rotation}.")


class PushTKickWrapper(gym.Wrapper):
    """Kicks gym-pusht's block before the env step at the scheduled ticks.

    The kick schedule of an episode is drawn from ``reset(seed=...)`` (a generator of its own, so the env's
    initial state is the same as without the wrapper). A kick that would put the block on the agent or
    outside the reset range is redrawn (up to 20 times, then skipped). The step on which a kick happened
    reports it in ``info["kick"]`` = {"step", "displacement", "rotation"}.
    """

    def __init__(self, env: gym.Env, schedule: KickSchedule | None = None, task_description: str = ""):
        super().__init__(env)
        # lerobot-eval asks every sub-env for these; a missing one kills AsyncVectorEnv's workers.
        self.task_description = self.task = task_description
        self.schedule = schedule or KickSchedule()
        self._rng = np.random.default_rng(0)
        self._kick_steps: set[int] = set()
        self._t = 0
        self.kicks: list[dict] = []

    def reset(self, *, seed: int | None = None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, 0x6B1C])  # independent of the env's own stream
        s = self.schedule
        steps = np.arange(s.first_step, s.last_step + 1)
        self._kick_steps = set(self._rng.choice(steps, size=s.num_kicks, replace=False).tolist())
        self._t = 0
        self.kicks = []
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        kick = self._kick() if self._t in self._kick_steps else None
        obs, reward, terminated, truncated, info = self.env.step(action)
        if kick is not None:
            info = {**info, "kick": kick}
        self._t += 1
        return obs, reward, terminated, truncated, info

    def _kick(self) -> dict | None:
        import shapely.geometry as sg

        from ..experts.pusht_expert import AGENT_RADIUS, block_polygon

        u = self.env.unwrapped
        s = self.schedule
        pose = np.array([u.block.position.x, u.block.position.y, u.block.angle])
        agent = sg.Point(np.array(u.agent.position)).buffer(AGENT_RADIUS + 2.0)
        for _ in range(20):
            direction = self._rng.uniform(0, 2 * math.pi)
            distance = self._rng.uniform(s.min_displacement, s.max_displacement)
            rotation = self._rng.uniform(-s.max_rotation, s.max_rotation)
            new = pose + np.array([distance * math.cos(direction), distance * math.sin(direction), rotation])
            in_range = np.all((new[:2] >= BLOCK_XY_RANGE[0]) & (new[:2] <= BLOCK_XY_RANGE[1]))
            if in_range and not block_polygon(new).intersects(agent):
                u.block.angle = float(new[2])  # angle first: pymunk turns about the centre of gravity
                u.block.position = (float(new[0]), float(new[1]))
                kick = {
                    "step": self._t,
                    "displacement": [float(new[0] - pose[0]), float(new[1] - pose[1])],
                    "rotation": float(rotation),
                }
                self.kicks.append(kick)
                return kick
        return None
