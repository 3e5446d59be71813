"""LeRobot env types provided by this package (registered when ``lerobot_tdp`` is imported, which LeRobot's
CLIs do through the plugin loader): ``--env.type=pusht_disturbed``."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import gymnasium as gym
from lerobot.envs.configs import EnvConfig, PushtEnv

from .disturbances import KickSchedule, PushTKickWrapper
from .pusht import TASK_DESCRIPTION


def make_kicked_pusht(gym_kwargs: dict, schedule: KickSchedule, disable_env_checker: bool = True) -> gym.Env:
    """One gym-pusht env with kicks. Module-level and importing gym_pusht itself, so it also works inside
    AsyncVectorEnv's forkserver workers (where a bare gym.make('gym_pusht/...') finds no registration)."""
    import gym_pusht  # noqa: F401

    env = gym.make("gym_pusht/PushT-v0", disable_env_checker=disable_env_checker, **gym_kwargs)
    return PushTKickWrapper(env, schedule, task_description=TASK_DESCRIPTION)


def make_vector_env(factory, n_envs: int, use_async_envs: bool) -> gym.vector.VectorEnv:
    from gymnasium.vector import AutoresetMode

    if use_async_envs and n_envs > 1:
        return gym.vector.AsyncVectorEnv(
            [factory] * n_envs, autoreset_mode=AutoresetMode.SAME_STEP, context="forkserver"
        )
    return gym.vector.SyncVectorEnv([factory] * n_envs, autoreset_mode=AutoresetMode.SAME_STEP)


@EnvConfig.register_subclass("pusht_disturbed")
@dataclass
class PushtDisturbedEnv(PushtEnv):
    """LeRobot's Push-T (same observations, features and fps) with seeded random kicks to the block."""

    # Kicks per episode, at distinct ticks drawn uniformly in [kick_first_step, kick_last_step].
    num_kicks: int = 2
    kick_first_step: int = 20
    kick_last_step: int = 150
    # Block displacement magnitude (px, random direction) and rotation bound (rad) of one kick.
    kick_min_displacement: float = 20.0
    kick_max_displacement: float = 50.0
    kick_max_rotation: float = 0.6

    @property
    def schedule(self) -> KickSchedule:
        return KickSchedule(
            num_kicks=self.num_kicks, first_step=self.kick_first_step, last_step=self.kick_last_step,
            min_displacement=self.kick_min_displacement, max_displacement=self.kick_max_displacement,
            max_rotation=self.kick_max_rotation,
        )

    def __post_init__(self):
        super().__post_init__()
        self.schedule  # validates the kick fields  # noqa: B018

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        factory = functools.partial(make_kicked_pusht, self.gym_kwargs, self.schedule, self.disable_env_checker)
        return {self.type: {0: make_vector_env(factory, n_envs, use_async_envs)}}
