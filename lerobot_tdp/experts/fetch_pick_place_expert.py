"""Scripted expert for Fetch pick-and-place (``lerobot_tdp.envs.fetch_pick_place``).

Phases: approach a point above the block with the fingers open → descend onto it → close → carry (up to at least
``CARRY_HEIGHT`` above the table first, then to the goal). If the block leaves the fingers during the carry (the
disturbance knocks it away), it goes back to the approach. Each episode draws its own speed (the fraction of the
remaining distance commanded a tick) and adds seeded Gaussian noise to the gripper command, so demonstrations vary
in pace and path. Privileged inputs: the block's and the goal's positions (which the policy observes too).
"""

from __future__ import annotations

import numpy as np

STEP = 0.05  # m of gripper displacement per unit of action (gymnasium-robotics' Fetch)
HOVER = 0.05  # m above the block the approach heads to
CARRY_HEIGHT = 0.06  # m above the table the block is carried at until it is above the goal
SPEED = (0.5, 0.9)  # fraction of the remaining distance commanded per tick, drawn per episode
NOISE_STD = 0.05  # action noise (units of STEP)
CLOSE_TICKS = (3, 5)  # ticks with closed fingers before lifting, drawn per episode
HELD = 0.03  # m: farther than this from the fingers' centre, the block is not held


class FetchPickPlaceExpert:
    def __init__(self, noise_std: float = NOISE_STD):
        self.noise_std = noise_std
        self.reset()

    def reset(self, seed: int | None = None):
        self.rng = np.random.default_rng([seed if seed is not None else 0, 0xE4])
        self.speed = float(self.rng.uniform(*SPEED))
        self.close_ticks = int(self.rng.integers(CLOSE_TICKS[0], CLOSE_TICKS[1] + 1))
        self.phase, self.closed_for = "approach", 0

    def act(self, env) -> np.ndarray:
        """Next action for a ``FetchPickPlaceEnv`` (reads its last observation)."""
        obs = env.fetch_observation  # gymnasium-robotics' own observation dict
        o = obs["observation"]
        grip, block, goal = o[0:3], o[3:6], np.asarray(obs["desired_goal"])
        table = env.fetch.height_offset
        rel = block - grip
        if self.phase == "carry" and np.linalg.norm(rel) > HELD:  # the block got away: pick it up again
            self.phase, self.closed_for = "approach", 0
        fingers = 1.0
        if self.phase == "approach":
            target = block + [0.0, 0.0, HOVER]
            if np.linalg.norm((target - grip)[:2]) < 0.01 and abs(target[2] - grip[2]) < 0.02:
                self.phase = "descend"
        if self.phase == "descend":
            target = block.copy()
            if np.linalg.norm((block - grip)[:2]) > 0.02:
                target[2] += HOVER  # drifted off the block: hover again
            if np.linalg.norm(block - grip) < 0.01:
                self.phase = "close"
        if self.phase == "close":
            target, fingers = block.copy(), -1.0
            self.closed_for += 1
            if self.closed_for >= self.close_ticks:
                self.phase = "carry"
        if self.phase == "carry":
            fingers = -1.0
            target = goal.copy()
            if np.linalg.norm((goal - block)[:2]) > 0.02:
                target[2] = max(goal[2], table + CARRY_HEIGHT)
        move = self.speed * (target - grip) / STEP + self.rng.normal(0.0, self.noise_std, 3)
        return np.array([*np.clip(move, -1.0, 1.0), fingers], dtype=np.float32)
