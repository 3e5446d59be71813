"""Makes the tasks' simulators unimportable, as in a core install of lerobot_policy_tdp (no [pusht] / [tactile]
extra): put this folder on PYTHONPATH. Any import of them raises ModuleNotFoundError and is logged to
$LEAN_ENV_LOG, so a test can also see that nothing tried."""

import importlib.abc
import os
import sys

BLOCKED = ("gym_pusht", "pymunk", "shapely", "mujoco", "pygame")


class _NoSimulators(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname.split(".")[0] in BLOCKED:
            log = os.environ.get("LEAN_ENV_LOG")
            if log:
                with open(log, "a") as f:
                    f.write(fullname + "\n")
            raise ModuleNotFoundError(f"No module named '{fullname}' (blocked: core install)", name=fullname)
        return None


sys.meta_path.insert(0, _NoSimulators())
