"""LeRobot env types provided by this package (registered when ``lerobot_tdp`` is imported, which LeRobot's
CLIs do through the plugin loader): ``--env.type=pusht_disturbed``, ``tactile_grasp``, ``fetch_pick_place`` and
``shadow_hand_touch``."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig, PushtEnv
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from .disturbances import KickSchedule, PushTKickWrapper
from .pusht import TASK_DESCRIPTION


def make_kicked_pusht(gym_kwargs: dict, schedule: KickSchedule, disable_env_checker: bool = True) -> gym.Env:
    """One gym-pusht env with kicks. Module-level and importing gym_pusht itself, so it also works inside
    AsyncVectorEnv's forkserver workers (where a bare gym.make('gym_pusht/...') finds no registration)."""
    from ..extras import require

    require("gym_pusht", "--env.type=pusht_disturbed")  # registers gym_pusht/PushT-v0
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
    # "away_from_goal": a kick never raises the block's goal coverage nor brings it nearer the goal, so a policy
    # that stays still scores what it scores undisturbed; "any": kicks in any direction (they can help).
    kick_direction: str = "away_from_goal"

    @property
    def schedule(self) -> KickSchedule:
        return KickSchedule(
            num_kicks=self.num_kicks,
            first_step=self.kick_first_step,
            last_step=self.kick_last_step,
            min_displacement=self.kick_min_displacement,
            max_displacement=self.kick_max_displacement,
            max_rotation=self.kick_max_rotation,
            direction=self.kick_direction,
        )

    def __post_init__(self):
        super().__post_init__()
        self.schedule  # validates the kick fields  # noqa: B018

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        factory = functools.partial(make_kicked_pusht, self.gym_kwargs, self.schedule, self.disable_env_checker)
        return {self.type: {0: make_vector_env(factory, n_envs, use_async_envs)}}


def make_tactile_grasp(gym_kwargs: dict, max_episode_steps: int) -> gym.Env:
    """One TactileGrasp env behind gymnasium's TimeLimit (lerobot-eval reads ``_max_episode_steps``).
    Module-level so that AsyncVectorEnv's forkserver workers can build it."""
    from ..extras import require
    from . import TACTILE_GRASP_ID, register_gym_envs

    require("mujoco", "--env.type=tactile_grasp")
    register_gym_envs()
    return gym.make(TACTILE_GRASP_ID, max_episode_steps=max_episode_steps, disable_env_checker=True, **gym_kwargs)


@EnvConfig.register_subclass("tactile_grasp")
@dataclass
class TactileGraspEnvConfig(EnvConfig):
    """The MuJoCo fragile grasp-and-lift task (``lerobot_tdp/TactileGrasp-v0``): proprioception
    (``observation.state``), dense tactile pads (``observation.tactile``) and, with
    ``obs_type=pixels_agent_pos``, cameras ``observation.images.top`` / ``observation.images.wrist``."""

    task: str | None = "TactileGrasp-v0"
    fps: int = 50
    episode_length: int = 300
    # "agent_pos" (proprioception + tactile) or "pixels_agent_pos" (+ the two cameras).
    obs_type: str = "agent_pos"
    render_mode: str = "rgb_array"
    # Side of the square camera images in observations.
    image_size: int = 96
    # Side of the square frames of rollout videos (lerobot-eval --eval.n_episodes_to_render...).
    visualization_size: int = 256
    # Taxel grid per pad (width, height): 2 × 3 × w × h tactile values.
    taxels: tuple[int, int] = (16, 24)
    # Extra downward pull on the box during the lift (reactivity test).
    disturbance: bool = False
    # What observation.environment_state holds: "object" (the box's position on the table, measured before the
    # grasp) or "object_tactile" (the tactile vector appended to it, for LeRobot's Diffusion Policy, which reads no
    # other low-dimensional input; train it on data converted with lerobot-tdp-convert).
    environment_state: str = "object"
    # "rate" (hand x/y targets, z and squeeze rates; the default, what lerobot-tdp-collect records) or "target"
    # (hand xyz targets and the squeeze force itself).
    action_mode: str = "rate"
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        from .tactile_grasp import ACTION_MODES, CAMERAS, ENVIRONMENT_STATES, OBS_TYPES, state_dim, tactile_dim

        if self.obs_type not in OBS_TYPES:
            raise ValueError(f"--env.obs_type={self.obs_type!r} is not one of {OBS_TYPES}.")
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"--env.action_mode={self.action_mode!r} is not one of {ACTION_MODES}.")
        n_tactile = tactile_dim(self.taxels)
        n_state = state_dim(self.action_mode)
        if self.environment_state not in ENVIRONMENT_STATES:
            raise ValueError(f"--env.environment_state={self.environment_state!r} is not one of {ENVIRONMENT_STATES}.")
        with_touch = self.environment_state == "object_tactile"
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(n_state,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(2 + (n_tactile if with_touch else 0),)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE, "environment_state": OBS_ENV_STATE}
        if not with_touch:
            self.features["tactile"] = PolicyFeature(type=FeatureType.STATE, shape=(n_tactile,))
            self.features_map["tactile"] = "observation.tactile"
        if self.obs_type == "pixels_agent_pos":
            for cam in CAMERAS:
                self.features[f"pixels/{cam}"] = PolicyFeature(
                    type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3)
                )
                self.features_map[f"pixels/{cam}"] = f"{OBS_IMAGES}.{cam}"

    @property
    def gym_kwargs(self) -> dict:
        return {
            "obs_type": self.obs_type,
            "render_mode": self.render_mode,
            "image_size": self.image_size,
            "taxels": tuple(self.taxels),
            "disturbance": self.disturbance,
            "visualization_size": self.visualization_size,
            "environment_state": self.environment_state,
            "action_mode": self.action_mode,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        factory = functools.partial(make_tactile_grasp, self.gym_kwargs, self.episode_length)
        return {self.type: {0: make_vector_env(factory, n_envs, use_async_envs)}}


def make_time_limited(env_class: str, gym_kwargs: dict, max_episode_steps: int) -> gym.Env:
    """One ``env_class`` ("module:Class" in lerobot_tdp.envs) behind gymnasium's TimeLimit (lerobot-eval reads
    ``_max_episode_steps``). Module-level and named by string, so AsyncVectorEnv's workers can build it."""
    import importlib

    module, cls = env_class.split(":")
    env = getattr(importlib.import_module(f"{__package__}.{module}"), cls)(**gym_kwargs)
    return gym.wrappers.TimeLimit(env, max_episode_steps=max_episode_steps)


@EnvConfig.register_subclass("fetch_pick_place")
@dataclass
class FetchPickPlaceEnvConfig(EnvConfig):
    """gymnasium-robotics' ``FetchPickAndPlace-v4`` in LeRobot's keys (``lerobot_tdp.envs.fetch_pick_place``):
    ``observation.state`` (gripper position, velocity, fingers), ``observation.environment_state`` (the block
    relative to the gripper, and the goal), a 4-D action. Needs the ``robotics`` extra."""

    task: str | None = "FetchPickAndPlace-v4"
    fps: int = 25
    episode_length: int = 100
    render_mode: str = "rgb_array"
    # Side of the square frames of rollout videos.
    visualization_size: int = 256
    # Knock the carried block out of the fingers once, at a seeded tick and place (reactivity test).
    disturbance: bool = False
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        from .fetch_pick_place import ENV_STATE_NAMES, STATE_NAMES

        if self.episode_length < 1:
            raise ValueError(f"--env.episode_length must be >= 1, got {self.episode_length}.")
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_NAMES),)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(len(ENV_STATE_NAMES),)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE, "environment_state": OBS_ENV_STATE}

    @property
    def gym_kwargs(self) -> dict:
        return {
            "render_mode": self.render_mode,
            "visualization_size": self.visualization_size,
            "disturbance": self.disturbance,
        }

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        factory = functools.partial(
            make_time_limited, "fetch_pick_place:FetchPickPlaceEnv", self.gym_kwargs, self.episode_length
        )
        return {self.type: {0: make_vector_env(factory, n_envs, use_async_envs)}}


@EnvConfig.register_subclass("shadow_hand_touch")
@dataclass
class ShadowHandTouchEnvConfig(EnvConfig):
    """gymnasium-robotics' ``HandManipulate*_ContinuousTouchSensors`` tasks (``--env.task``) in LeRobot's keys
    (``lerobot_tdp.envs.shadow_hand_touch``): the 92 touch readings as ``observation.tactile``, the hand and the
    object as ``observation.state``, the goal pose as ``observation.environment_state``; 20-D action. Needs the
    ``robotics`` extra; no expert comes with it (bring demonstrations)."""

    task: str | None = "HandManipulateBlock_ContinuousTouchSensors-v1"
    fps: int = 25
    episode_length: int = 100
    render_mode: str = "rgb_array"
    visualization_size: int = 256
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        from .shadow_hand_touch import N_ACTION, N_GOAL, N_STATE, N_TOUCH, check_task

        check_task(self.task)
        if self.episode_length < 1:
            raise ValueError(f"--env.episode_length must be >= 1, got {self.episode_length}.")
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(N_ACTION,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(N_STATE,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(N_GOAL,)),
            "tactile": PolicyFeature(type=FeatureType.STATE, shape=(N_TOUCH,)),
        }
        self.features_map = {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
            "tactile": "observation.tactile",
        }

    @property
    def gym_kwargs(self) -> dict:
        return {"task": self.task, "render_mode": self.render_mode, "visualization_size": self.visualization_size}

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        factory = functools.partial(
            make_time_limited, "shadow_hand_touch:ShadowHandTouchEnv", self.gym_kwargs, self.episode_length
        )
        return {self.type: {0: make_vector_env(factory, n_envs, use_async_envs)}}
