"""Push-T demonstrations: gym-pusht driven by the privileged planning expert, in LeRobot's PushtEnv keys.

Keys match ``lerobot-eval --env.type=pusht`` so a policy trained on the data runs there directly:
``state`` variant = ``observation.state`` (agent xy) + ``observation.environment_state`` (8 block keypoints,
``--env.obs_type=environment_state_agent_pos``); ``image`` variant = ``observation.state`` +
``observation.image`` (96×96 RGB, ``--env.obs_type=pixels_agent_pos``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .tasks import EpisodeRecord, Perturbation, PerturbationBursts, Task, record_expert_episode

TASK_DESCRIPTION = "Push the T-shaped block onto the T-shaped target."
GYM_ID = "gym_pusht/PushT-v0"
GYM_OBS_TYPES = {"state": "environment_state_agent_pos", "image": "pixels_agent_pos"}
MAX_EPISODE_STEPS = 300


def make_pusht_env(obs_type: str = "state", **kwargs) -> gym.Env:
    import gym_pusht  # noqa: F401  registers gym_pusht/PushT-v0

    return gym.make(GYM_ID, obs_type=GYM_OBS_TYPES[obs_type], max_episode_steps=MAX_EPISODE_STEPS, **kwargs)


def observation_to_frame(obs: dict) -> dict[str, np.ndarray]:
    """gym-pusht's observation dict → LeRobot dataset keys (as LeRobot's preprocess_observation maps them)."""
    frame = {"observation.state": np.asarray(obs["agent_pos"], dtype=np.float32)}
    if "environment_state" in obs:
        frame["observation.environment_state"] = np.asarray(obs["environment_state"], dtype=np.float32)
    if "pixels" in obs:
        frame["observation.image"] = np.asarray(obs["pixels"], dtype=np.uint8)
    return frame


class PushTTask(Task):
    name = "pusht"
    fps = 10
    description = TASK_DESCRIPTION
    obs_types = tuple(GYM_OBS_TYPES)

    def features(self, obs_type: str) -> dict:
        self.check_obs_type(obs_type)
        features = {
            "observation.state": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
            "action": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]},
        }
        if obs_type == "state":
            features["observation.environment_state"] = {"dtype": "float32", "shape": (16,), "names": None}
        else:
            features["observation.image"] = {
                "dtype": "image",
                "shape": (96, 96, 3),
                "names": ["height", "width", "channel"],
            }
        return features

    def run_expert_episode(
        self,
        obs_type: str,
        seed: int,
        max_steps: int = MAX_EPISODE_STEPS,
        perturbation: Perturbation | None = None,
        expert_options: dict[str, float] | None = None,
        ticks_after_success: int = 0,
    ) -> EpisodeRecord:
        """Run the expert from ``env.reset(seed=seed)`` until success or ``max_steps`` steps."""
        self.expert_parameters(expert_options)  # no tunable parameters: any option is an error
        from ..experts.pusht_expert import PushTExpert

        env = make_pusht_env(obs_type)
        expert = PushTExpert()
        expert.reset(seed)
        perturb = (
            PerturbationBursts(perturbation, perturb_pusher, seed) if perturbation and perturbation.enabled else None
        )
        # float32 actions: exactly what is recorded is what is executed (unless perturbed)
        return record_expert_episode(
            env, lambda: expert.act(env.unwrapped), observation_to_frame, seed, max_steps, perturb, ticks_after_success
        )


PERTURB_PX = 20.0  # std of a perturbation burst's pusher offset at scale 1


def perturb_pusher(rng: np.random.Generator, scale: float):
    """One burst: the pusher target shifted by a seeded offset (px), kept inside the workspace."""
    offset = rng.normal(0.0, PERTURB_PX * scale, 2)
    return lambda action: np.clip(action + offset, 0.0, 512.0)
