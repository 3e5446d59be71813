"""Disturbances that test reactivity: random kicks to the Push-T block (displacement + rotation) at random
ticks, seeded so that every policy meets the same kicks on the same seeds.

By default a kick moves the block away from its goal (``direction="away_from_goal"``): a draw that would cover
more of the goal, or bring the T's outline nearer to it, is redrawn. Push-T scores an episode by its best moment,
so kicks that may help (``"any"``) raise a passive policy's score: a still agent that never touches the block
scores more under them than without them, while under kicks away from the goal it scores exactly what it scores
undisturbed, and a policy's disturbed score measures how it recovers."""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

# A kicked block stays wholly inside this square: 5 px inside gym-pusht's walls (at 5 and 506 px).
ARENA = (10.0, 501.0)
KICK_DIRECTIONS = ("away_from_goal", "any")
MAX_DRAWS = 50  # a kick with no acceptable draw among these is skipped (reported in ``kicks_skipped``)


@dataclass
class KickSchedule:
    """How the block is kicked in one episode."""

    num_kicks: int = 2
    first_step: int = 20  # kicks happen at distinct ticks drawn uniformly in [first_step, last_step]
    last_step: int = 150
    min_displacement: float = 20.0  # px, magnitude drawn uniformly in [min, max], random direction
    max_displacement: float = 50.0
    max_rotation: float = 0.6  # rad, drawn uniformly in [-max, max]
    # "away_from_goal": redraw a kick that would raise the block's goal coverage or bring its outline nearer the
    # goal pose; "any": keep every draw that leaves the block inside the arena and off the agent.
    direction: str = "away_from_goal"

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
        if self.direction not in KICK_DIRECTIONS:
            raise ValueError(f"direction must be one of {KICK_DIRECTIONS}, got {self.direction!r}.")


class PushTKickWrapper(gym.Wrapper):
    """Kicks gym-pusht's block before the env step at the scheduled ticks.

    The kick schedule of an episode is drawn from ``reset(seed=...)`` (a generator of its own, so the env's
    initial state is the same as without the wrapper). A draw that would put the block on the agent or outside
    the arena, or (``away_from_goal``) nearer its goal, is redrawn, up to ``MAX_DRAWS`` times; then the kick is
    skipped and counted in ``kicks_skipped``. The step on which a kick happened reports it in ``info["kick"]`` =
    {"step", "displacement", "rotation"}.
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
        self.kicks_skipped = 0

    def reset(self, *, seed: int | None = None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, 0x6B1C])  # independent of the env's own stream
        s = self.schedule
        steps = np.arange(s.first_step, s.last_step + 1)
        self._kick_steps = set(self._rng.choice(steps, size=s.num_kicks, replace=False).tolist())
        self._t = 0
        self.kicks = []
        self.kicks_skipped = 0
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

        from ..experts.pusht_expert import AGENT_RADIUS

        u = self.env.unwrapped
        s = self.schedule
        pose = np.array([u.block.position.x, u.block.position.y, u.block.angle])
        agent = sg.Point(np.array(u.agent.position)).buffer(AGENT_RADIUS + 2.0)
        for _ in range(MAX_DRAWS):
            direction = self._rng.uniform(0, 2 * math.pi)
            distance = self._rng.uniform(s.min_displacement, s.max_displacement)
            rotation = self._rng.uniform(-s.max_rotation, s.max_rotation)
            new = pose + np.array([distance * math.cos(direction), distance * math.sin(direction), rotation])
            if self._acceptable(pose, new, agent):
                u.block.angle = float(new[2])  # angle first: pymunk turns about the centre of gravity
                u.block.position = (float(new[0]), float(new[1]))
                kick = {
                    "step": self._t,
                    "displacement": [float(new[0] - pose[0]), float(new[1] - pose[1])],
                    "rotation": float(rotation),
                }
                self.kicks.append(kick)
                return kick
        self.kicks_skipped += 1
        return None

    def _acceptable(self, pose: np.ndarray, new: np.ndarray, agent) -> bool:
        import shapely.geometry as sg

        from ..experts.pusht_expert import block_polygon

        block = block_polygon(new)
        if not block.within(sg.box(ARENA[0], ARENA[0], ARENA[1], ARENA[1])) or block.intersects(agent):
            return False
        if self.schedule.direction == "any":
            return True
        return goal_coverage(new) <= goal_coverage(pose) and goal_distance(new) >= goal_distance(pose)


def goal_coverage(block_pose: np.ndarray) -> float:
    """The fraction of the goal T that the block at ``block_pose`` (x, y, angle) covers: gym-pusht's coverage."""
    from ..experts.pusht_expert import GOAL_POSE, block_polygon

    goal = block_polygon(GOAL_POSE)
    return block_polygon(block_pose).intersection(goal).area / goal.area


def goal_distance(block_pose: np.ndarray) -> float:
    """Mean squared distance (px²) between the block's outline points and the goal's (the expert's pose cost)."""
    from ..experts.pusht_expert import pose_cost

    return pose_cost(block_pose)
