"""TDP under LeRobot's async inference (``lerobot.async_inference``: a robot client streams observations to
a policy server that answers with action chunks from ``predict_action_chunk``).

LeRobot 0.6.1's policy server neither loads plugins nor serves types outside its built-in list, so start
it through this wrapper, which does both and then runs LeRobot's own server with the same flags:

    lerobot-tdp-policy-server --host=127.0.0.1 --port=8080 --fps=30

The robot client is LeRobot's, unchanged (it loads plugins itself):
``python -m lerobot.async_inference.robot_client --policy_type=tdp --pretrained_name_or_path=... ...``.
A chunk is TDP's DDIM sample followed by the field streamed open-loop on that observation; between chunks
the client keeps executing, so per-tick reactivity needs the synchronous paths (``select_action``).
"""

from __future__ import annotations

POLICY_TYPE = "tdp"


def enable_tdp_in_policy_server() -> None:
    """Register the plugin and add ``tdp`` to the server's list of servable policy types (idempotent)."""
    from lerobot.async_inference import constants

    import lerobot_tdp  # noqa: F401  registers --policy.type=tdp

    if POLICY_TYPE not in constants.SUPPORTED_POLICIES:
        constants.SUPPORTED_POLICIES.append(POLICY_TYPE)  # the server module holds this same list object


def serve_cli() -> None:
    enable_tdp_in_policy_server()
    from lerobot.async_inference.policy_server import serve

    serve()
