"""Makes the tasks' simulators unimportable, as in a core install of lerobot_policy_tdp (no [pusht] / [tactile]
extra): put this folder on PYTHONPATH. Any import of them raises ModuleNotFoundError and is logged to
$LEAN_ENV_LOG, so a test can also see that nothing tried."""

import importlib.abc
import importlib.util
import os
import sys

BLOCKED = ("gym_pusht", "pymunk", "shapely", "mujoco", "pygame", "gymnasium_robotics")


def _blocked(fullname: str) -> bool:
    return fullname.split(".")[0] in BLOCKED


class _NoSimulators(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if _blocked(fullname):
            log = os.environ.get("LEAN_ENV_LOG")
            if log:
                with open(log, "a") as f:
                    f.write(fullname + "\n")
            raise ModuleNotFoundError(f"No module named '{fullname}' (blocked: core install)", name=fullname)
        return None


_find_spec = importlib.util.find_spec


def _find_spec_as_if_absent(name, package=None):
    # An availability probe (LeRobot's is_package_available) sees a missing package, as in a real core install;
    # it is not an import attempt, so it is not logged.
    return None if _blocked(name) else _find_spec(name, package)


importlib.util.find_spec = _find_spec_as_if_absent
sys.meta_path.insert(0, _NoSimulators())
