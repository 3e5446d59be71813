"""Environments, their LeRobot env types and demonstration tasks. Registering the gymnasium id here keeps
``import lerobot_tdp`` free of MuJoCo until the tactile env is actually made."""

import gymnasium as gym

TACTILE_GRASP_ID = "lerobot_tdp/TactileGrasp-v0"


def register_gym_envs() -> None:
    if TACTILE_GRASP_ID not in gym.registry:
        gym.register(
            TACTILE_GRASP_ID, entry_point="lerobot_tdp.envs.tactile_grasp:TactileGraspEnv", max_episode_steps=300
        )
