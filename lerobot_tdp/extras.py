"""Optional dependencies: the core install brings the policy; the tasks' simulators are extras.

pip install lerobot_policy_tdp            # the tdp policy, its processors and encoders
pip install "lerobot_policy_tdp[pusht]"   # + gym-pusht, pymunk, shapely: Push-T, its expert and kicks
pip install "lerobot_policy_tdp[tactile]" # + mujoco: the tactile grasp task
pip install "lerobot_policy_tdp[robotics]"  # + gymnasium-robotics: Fetch pick-and-place, Shadow-hand touch
pip install "lerobot_policy_tdp[sim]"     # all of them
"""

from __future__ import annotations

import importlib

EXTRAS = {
    "gym_pusht": "pusht",
    "pymunk": "pusht",
    "shapely": "pusht",
    "mujoco": "tactile",
    "gymnasium_robotics": "robotics",
}


def require(module: str, purpose: str):
    """Import ``module`` or raise an ImportError that names the extra to install for ``purpose``."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        extra = EXTRAS.get(module, "sim")
        raise ImportError(
            f"{purpose} needs `{module}`, which the core install of lerobot_policy_tdp leaves out: "
            f"pip install 'lerobot_policy_tdp[{extra}]' (or [sim] for every task)."
        ) from e
