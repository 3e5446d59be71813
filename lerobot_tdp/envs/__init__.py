"""Environments, their LeRobot env types and demonstration tasks. Registering the gymnasium id here keeps
``import lerobot_tdp`` free of MuJoCo until the tactile env is actually made."""

import os

# Headless rendering for every MuJoCo env here (the tactile grasp, gymnasium-robotics' Fetch and Shadow hand): it
# must be set before mujoco is first imported, and gymnasium-robotics imports it with GLFW's default otherwise,
# after which no EGL renderer can be made in that process. A user's own MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402

TACTILE_GRASP_ID = "lerobot_tdp/TactileGrasp-v0"


def register_gym_envs() -> None:
    if TACTILE_GRASP_ID not in gym.registry:
        gym.register(
            TACTILE_GRASP_ID, entry_point="lerobot_tdp.envs.tactile_grasp:TactileGraspEnv", max_episode_steps=300
        )
