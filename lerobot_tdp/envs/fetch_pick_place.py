"""Fetch pick-and-place (gymnasium-robotics' ``FetchPickAndPlace-v4``) in LeRobot's keys, with a disturbance.

Observation (LeRobot's ``preprocess_observation`` maps the keys): ``agent_pos`` → ``observation.state`` (10):
gripper position (m), its velocity (m per tick), the two finger positions and their velocities;
``environment_state`` → ``observation.environment_state`` (15): the block's position relative to the gripper,
its rotation (Euler), its linear (relative to the gripper) and angular velocity (per tick), and the goal
position. Action (4): gripper displacement in [-1, 1] (× 5 cm a tick) and the finger command (−1 close, +1 open).
An episode ends on success (the block within 5 cm of the goal, gymnasium-robotics' rule) or at
``episode_length``; ``info["is_success"]`` is that rule. 25 ticks a second.

Disturbance (``disturbance=True``): once the block is carried (``CARRIED_LIFT`` above the table), at a seeded
tick of the carry it is knocked out of the fingers onto the table 6–10 cm away (random direction, inside the
reset range), at rest; the step it happened on reports ``info["displacement"]``. The policy has to notice the
empty grip and pick the block up again.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .robotics_compat import make_robotics_env
from .tasks import EpisodeRecord, Perturbation, PerturbationBursts, Task, record_expert_episode

GYM_ID = "FetchPickAndPlace-v4"
FPS = 25  # 20 substeps of 2 ms
MAX_EPISODE_STEPS = 100
TASK_DESCRIPTION = "Pick up the block and place it at the red target."
STATE_NAMES = ["grip_x", "grip_y", "grip_z", "grip_vx", "grip_vy", "grip_vz", "finger_l", "finger_r"]
STATE_NAMES += ["finger_l_vel", "finger_r_vel"]
ENV_STATE_NAMES = [f"block_rel_{a}" for a in "xyz"] + [f"block_rot_{a}" for a in "xyz"]
ENV_STATE_NAMES += (
    [f"block_vel_{a}" for a in "xyz"] + [f"block_angvel_{a}" for a in "xyz"] + ["goal_x", "goal_y", "goal_z"]
)
ACTION_NAMES = ["dx", "dy", "dz", "fingers"]
CARRIED_LIFT = 0.02  # m above the table at which the block counts as carried
DISPLACEMENT_RANGE = (0.06, 0.10)  # m, the block's displacement when knocked out of the fingers
DISPLACEMENT_DELAY = (0, 3)  # ticks after the block first counts as carried


def split_fetch_observation(obs: dict) -> dict[str, np.ndarray]:
    """gymnasium-robotics' Fetch observation dict → this env's ``agent_pos`` and ``environment_state``."""
    o = np.asarray(obs["observation"], dtype=np.float32)  # (25,)
    grip_pos, rel_pos, fingers, rot = o[0:3], o[6:9], o[9:11], o[11:14]
    velp, velr, grip_velp, finger_vel = o[14:17], o[17:20], o[20:23], o[23:25]
    goal = np.asarray(obs["desired_goal"], dtype=np.float32)
    return {
        "agent_pos": np.concatenate([grip_pos, grip_velp, fingers, finger_vel]),  # (10,)
        "environment_state": np.concatenate([rel_pos, rot, velp, velr, goal]),  # (15,)
    }


class FetchPickPlaceEnv(gym.Env):
    """See the module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(self, render_mode: str | None = "rgb_array", visualization_size: int = 256, disturbance: bool = False):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}; only 'rgb_array' (or None) is supported.")
        self.render_mode, self.disturbance = render_mode, disturbance
        self.task = self.task_description = TASK_DESCRIPTION
        # gymnasium-robotics' env (its model, data and goal: for the expert, the disturbance and tests)
        self.fetch = make_robotics_env(GYM_ID, render_mode, visualization_size, "The fetch_pick_place env")
        self.fetch_observation: dict = {}  # the last observation in gymnasium-robotics' own keys
        self.observation_space = spaces.Dict(
            {
                "agent_pos": spaces.Box(-np.inf, np.inf, (len(STATE_NAMES),), np.float32),
                "environment_state": spaces.Box(-np.inf, np.inf, (len(ENV_STATE_NAMES),), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self._rng = np.random.default_rng(0)
        self._displace_at: int | None = None
        self.displacements: list[dict] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._rng = np.random.default_rng([seed, 0xFE7C])  # independent of the env's own stream
        self._delay = int(self._rng.integers(DISPLACEMENT_DELAY[0], DISPLACEMENT_DELAY[1] + 1))
        self._displace_at, self._t = None, 0
        self.displacements = []
        obs, info = self.fetch.reset(seed=seed, options=options)
        self.fetch_observation = obs
        return split_fetch_observation(obs), {"is_success": bool(info.get("is_success", False))}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (4,):
            raise ValueError(f"fetch_pick_place action must have shape (4,), got {action.shape}.")
        displacement = self._maybe_displace() if self.disturbance else None
        obs, reward, _, _, info = self.fetch.step(np.clip(action, -1.0, 1.0))
        self.fetch_observation, self._t = obs, self._t + 1
        success = bool(info["is_success"])
        info = {"is_success": success}
        if displacement is not None:
            info["displacement"] = displacement
        return split_fetch_observation(obs), float(reward), success, False, info

    def render(self):
        return self.fetch.render()

    def close(self):
        self.fetch.close()

    def block_height(self) -> float:
        """The block's height above its resting height on the table (m)."""
        u = self.fetch
        return float(self.fetch_observation["achieved_goal"][2] - u.height_offset)

    def _maybe_displace(self) -> dict | None:
        if self.displacements:
            return None
        if self._displace_at is None and self.block_height() > CARRIED_LIFT:
            self._displace_at = self._t + self._delay
        if self._displace_at is None or self._t < self._displace_at:
            return None
        return self._displace()

    def _displace(self) -> dict:
        import mujoco
        from gymnasium_robotics.utils import mujoco_utils

        u = self.fetch
        qpos = mujoco_utils.get_joint_qpos(u.model, u.data, "object0:joint")  # (7,) x y z qw qx qy qz
        centre, reach = u.initial_gripper_xpos[:2], u.obj_range
        for _ in range(20):
            angle = self._rng.uniform(0, 2 * math.pi)
            distance = self._rng.uniform(*DISPLACEMENT_RANGE)
            xy = qpos[:2] + distance * np.array([math.cos(angle), math.sin(angle)])
            if np.all(np.abs(xy - centre) <= reach):
                break
        else:
            xy = np.clip(xy, centre - reach, centre + reach)
        new = np.array([*xy, u.height_offset, 1.0, 0.0, 0.0, 0.0])
        mujoco_utils.set_joint_qpos(u.model, u.data, "object0:joint", new)
        mujoco_utils.set_joint_qvel(u.model, u.data, "object0:joint", np.zeros(6))
        mujoco.mj_forward(u.model, u.data)
        event = {"step": self._t, "displacement": [float(xy[0] - qpos[0]), float(xy[1] - qpos[1])]}
        self.displacements.append(event)
        return event


def run_expert(
    seed: int, disturbance: bool = False, max_steps: int = MAX_EPISODE_STEPS, env: FetchPickPlaceEnv | None = None
) -> tuple[bool, int, FetchPickPlaceEnv]:
    """The scripted expert from ``reset(seed=seed)`` until success or ``max_steps``: (success, ticks, the env, whose
    ``displacements`` say whether it was disturbed). Pass ``env`` to reuse one across seeds."""
    from ..experts.fetch_pick_place_expert import FetchPickPlaceExpert

    env = env or FetchPickPlaceEnv(render_mode=None, disturbance=disturbance)
    expert = FetchPickPlaceExpert()
    expert.reset(seed)
    env.reset(seed=seed)
    for t in range(max_steps):
        if env.step(expert.act(env))[2]:
            return True, t + 1, env
    return False, max_steps, env


class FetchPickPlaceTask(Task):
    """``lerobot-tdp-collect --task=fetch_pick_place``: the scripted expert on this env."""

    name = "fetch_pick_place"
    fps = FPS
    description = TASK_DESCRIPTION
    obs_types = ("state",)

    def features(self, obs_type: str) -> dict:
        self.check_obs_type(obs_type)
        return {
            "observation.state": {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": STATE_NAMES},
            "observation.environment_state": {
                "dtype": "float32",
                "shape": (len(ENV_STATE_NAMES),),
                "names": ENV_STATE_NAMES,
            },
            "action": {"dtype": "float32", "shape": (4,), "names": ACTION_NAMES},
        }

    def run_expert_episode(
        self,
        obs_type: str,
        seed: int,
        max_steps: int = MAX_EPISODE_STEPS,
        perturbation: Perturbation | None = None,
        expert_options: dict[str, float] | None = None,
        ticks_after_success: int = 0,
    ) -> EpisodeRecord:
        """Run the scripted expert from ``reset(seed=seed)`` until success or ``max_steps`` steps."""
        self.expert_parameters(expert_options)  # no tunable parameters: any option is an error
        from ..experts.fetch_pick_place_expert import FetchPickPlaceExpert

        self.check_obs_type(obs_type)
        env = FetchPickPlaceEnv(render_mode=None)
        expert = FetchPickPlaceExpert()
        expert.reset(seed)
        perturb = (
            PerturbationBursts(perturbation, perturb_gripper, seed) if perturbation and perturbation.enabled else None
        )
        return record_expert_episode(
            env,
            lambda: expert.act(env),
            lambda obs: {
                "observation.state": obs["agent_pos"],
                "observation.environment_state": obs["environment_state"],
            },
            seed,
            max_steps,
            perturb,
            ticks_after_success,
        )


PERTURB_STEP = 0.3  # std of a burst's gripper displacement command at scale 1 (× 5 cm a tick)


def perturb_gripper(rng: np.random.Generator, scale: float):
    """One burst: a seeded offset on the gripper's displacement command (the fingers are left alone)."""
    offset = np.array([*rng.normal(0.0, PERTURB_STEP * scale, 3), 0.0], dtype=np.float32)
    return lambda action: np.clip(action + offset, -1.0, 1.0)
