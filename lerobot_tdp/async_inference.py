"""TDP under LeRobot's async inference (``lerobot.async_inference``: a robot client streams observations to
a policy server that answers with action chunks from ``predict_action_chunk``).

LeRobot 0.6.1's policy server neither loads plugins nor serves types outside its built-in list, and its
observation conversion keeps only ``observation.state`` and camera images. Start it through this wrapper,
which registers ``tdp``, forwards every other observation vector the client sends (``observation.tactile``
and the like), then runs LeRobot's own server with the same flags:

    lerobot-tdp-policy-server --host=127.0.0.1 --port=8080 --fps=30

The robot client is LeRobot's, unchanged (it loads plugins itself):
``python -m lerobot.async_inference.robot_client --policy_type=tdp --pretrained_name_or_path=... ...``.
A tactile vector reaches the policy when the raw observation carries it under its dataset key (e.g.
``observation.tactile``: an array), or, for a vector feature listed in the client's ``lerobot_features`` with
per-value ``names``, as those named values.

A chunk is TDP's DDIM sample followed by the field streamed open-loop on that observation. The server calls
``predict_action_chunk`` on a policy whose history is empty, so the observation history is the current
observation repeated ``n_obs_steps`` times. Between chunks the client keeps executing, so per-tick reactivity
needs the synchronous paths (``select_action``).
"""

from __future__ import annotations

import numpy as np
import torch

POLICY_TYPE = "tdp"


def raw_observation_with_vectors(
    raw_observation: dict, lerobot_features: dict, policy_image_features: dict, convert=None
) -> dict:
    """LeRobot's ``raw_observation_to_observation`` (state and images), plus every other ``observation.*``
    vector: taken from the raw observation under its own key (an array), or built from the feature's per-value
    ``names``. Each becomes a float32 tensor with a batch dimension, (1, D)."""
    if convert is None:
        from lerobot.async_inference.helpers import raw_observation_to_observation as convert

    def extra_vector(key: str, ft: dict) -> bool:
        return key.startswith("observation.") and key != "observation.state" and ft.get("dtype") == "float32"

    # LeRobot's conversion builds every float feature from named values: give it the ones it handles.
    base = {k: ft for k, ft in lerobot_features.items() if not extra_vector(k, ft)}
    observation = convert(raw_observation, base, policy_image_features)
    for key, ft in lerobot_features.items():
        if not extra_vector(key, ft):
            continue
        names = ft.get("names")
        if key in raw_observation:
            observation[key] = _batched_vector(key, raw_observation[key])
        elif isinstance(names, list) and all(n in raw_observation for n in names):
            observation[key] = _batched_vector(key, [raw_observation[n] for n in names])
    for key, value in raw_observation.items():  # arrays the client sends under a dataset key it did not declare
        if key.startswith("observation.") and key not in observation and not key.startswith("observation.images"):
            observation[key] = _batched_vector(key, value)
    return observation


def _batched_vector(key: str, value) -> torch.Tensor:
    x = torch.as_tensor(np.asarray(value, dtype=np.float32))
    if x.ndim != 1:
        raise ValueError(f"Observation '{key}' sent to the policy server must be a vector, got shape {tuple(x.shape)}.")
    return x.unsqueeze(0)  # (1, D)


def enable_tdp_in_policy_server() -> None:
    """Register the plugin, add ``tdp`` to the server's servable policy types and make the server forward
    extra observation vectors (idempotent)."""
    from lerobot.async_inference import constants, policy_server

    import lerobot_tdp  # noqa: F401  registers --policy.type=tdp

    if POLICY_TYPE not in constants.SUPPORTED_POLICIES:
        constants.SUPPORTED_POLICIES.append(POLICY_TYPE)  # the server module holds this same list object
    original = policy_server.raw_observation_to_observation
    if getattr(original, "__name__", "") != "_with_vectors":

        def _with_vectors(raw, features, image_features):
            return raw_observation_with_vectors(raw, features, image_features, convert=original)

        policy_server.raw_observation_to_observation = _with_vectors


def serve_cli() -> None:
    enable_tdp_in_policy_server()
    from lerobot.async_inference.policy_server import serve

    serve()
