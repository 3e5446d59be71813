"""gymnasium-robotics' Shadow-hand touch tasks (``HandManipulate*_ContinuousTouchSensors``) in LeRobot's keys.

Observation: ``tactile`` → ``observation.tactile`` (the 92 touch sensors' readings); ``agent_pos`` →
``observation.state`` (61: the hand's 24 joint positions and 24 velocities, the object's 6 velocities and its
7-D pose); ``environment_state`` → ``observation.environment_state`` (the 7-D goal pose). Action: the 20
actuators in [-1, 1]. ``info["is_success"]`` is gymnasium-robotics' rule; an episode ends on success or at
``episode_length``.

No scripted expert exists for these tasks (their published policies are RL-trained and not obtainable offline):
``lerobot-tdp-collect --task=shadow_hand_touch --keep_failed=true`` records seeded exploratory motions, which
test a pipeline end to end; learning a policy needs demonstrations you bring.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .robotics_compat import make_robotics_env
from .tasks import EpisodeRecord, Perturbation, Task, record_expert_episode

DEFAULT_TASK = "HandManipulateBlock_ContinuousTouchSensors-v1"
FPS = 25
MAX_EPISODE_STEPS = 100
N_TOUCH, N_STATE, N_GOAL, N_ACTION = 92, 61, 7, 20
TASK_DESCRIPTION = "Rotate the object in the hand to the goal pose."


def check_task(task: str) -> None:
    if not (task.startswith("HandManipulate") and "_ContinuousTouchSensors" in task):
        raise ValueError(
            f"--env.task={task!r} is not a Shadow-hand touch task; use one of gymnasium-robotics' "
            f"HandManipulate*_ContinuousTouchSensors-v1 ids (e.g. {DEFAULT_TASK!r})."
        )


def split_hand_observation(obs: dict) -> dict[str, np.ndarray]:
    o = np.asarray(obs["observation"], dtype=np.float32)
    if o.shape != (N_STATE + N_TOUCH,):
        raise ValueError(f"expected a {N_STATE + N_TOUCH}-D touch-sensor observation, got shape {o.shape}.")
    return {
        "agent_pos": o[:N_STATE],  # (61,)
        "environment_state": np.asarray(obs["desired_goal"], dtype=np.float32),  # (7,)
        "tactile": o[N_STATE:],  # (92,)
    }


class ShadowHandTouchEnv(gym.Env):
    """See the module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(self, task: str = DEFAULT_TASK, render_mode: str | None = "rgb_array", visualization_size: int = 256):
        check_task(task)
        self.hand = make_robotics_env(task, render_mode, visualization_size, "The shadow_hand_touch env")
        self.render_mode = render_mode
        self.task = self.task_description = TASK_DESCRIPTION
        self.observation_space = spaces.Dict(
            {
                "agent_pos": spaces.Box(-np.inf, np.inf, (N_STATE,), np.float32),
                "environment_state": spaces.Box(-np.inf, np.inf, (N_GOAL,), np.float32),
                "tactile": spaces.Box(-np.inf, np.inf, (N_TOUCH,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (N_ACTION,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.hand.reset(seed=seed, options=options)
        return split_hand_observation(obs), {"is_success": bool(info.get("is_success", False))}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (N_ACTION,):
            raise ValueError(f"shadow_hand_touch action must have shape ({N_ACTION},), got {action.shape}.")
        obs, reward, _, _, info = self.hand.step(np.clip(action, -1.0, 1.0))
        success = bool(info["is_success"])
        return split_hand_observation(obs), float(reward), success, False, {"is_success": success}

    def render(self):
        return self.hand.render()

    def close(self):
        self.hand.close()


class ExploratoryMotion:
    """Seeded smooth random actuator commands (an Ornstein-Uhlenbeck process in [-1, 1]): not an expert."""

    def __init__(self, seed: int, theta: float = 0.15, sigma: float = 0.3):
        self.rng = np.random.default_rng([seed, 0x5A])
        self.theta, self.sigma = theta, sigma
        self.action = np.zeros(N_ACTION)

    def __call__(self) -> np.ndarray:
        self.action += -self.theta * self.action + self.sigma * self.rng.normal(size=N_ACTION)
        return np.clip(self.action, -1.0, 1.0).astype(np.float32)


class ShadowHandTouchTask(Task):
    """``lerobot-tdp-collect --task=shadow_hand_touch``: exploratory motions (see the module docstring)."""

    name = "shadow_hand_touch"
    fps = FPS
    description = TASK_DESCRIPTION
    obs_types = ("state",)

    def features(self, obs_type: str) -> dict:
        self.check_obs_type(obs_type)
        return {
            "observation.state": {"dtype": "float32", "shape": (N_STATE,), "names": None},
            "observation.environment_state": {"dtype": "float32", "shape": (N_GOAL,), "names": None},
            "observation.tactile": {"dtype": "float32", "shape": (N_TOUCH,), "names": None},
            "action": {"dtype": "float32", "shape": (N_ACTION,), "names": None},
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
        self.expert_parameters(expert_options)  # no tunable parameters: any option is an error
        self.check_obs_type(obs_type)
        if perturbation is not None and perturbation.enabled:
            raise ValueError("shadow_hand_touch records exploratory motions: recovery perturbations do not apply.")
        env = ShadowHandTouchEnv(render_mode=None)
        return record_expert_episode(
            env,
            ExploratoryMotion(seed),
            lambda obs: {
                "observation.state": obs["agent_pos"],
                "observation.environment_state": obs["environment_state"],
                "observation.tactile": obs["tactile"],
            },
            seed,
            max_steps,
            ticks_after_success=ticks_after_success,
        )
