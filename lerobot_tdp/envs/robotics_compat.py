"""gymnasium-robotics 1.4.x on mujoco >= 3.12: the one incompatibility, fixed where it lives.

``gymnasium_robotics.utils.mujoco_utils`` compares entries of ``model.jnt_type`` / ``model.eq_type`` (numpy
integers) with ``mujoco.mjtJoint`` / ``mujoco.mjtEq`` members. Newer mujoco's enums no longer compare equal to
numpy integers (``mujoco.mjtJoint.mjJNT_FREE == np.int32(0)`` is False), so every Fetch and Shadow-hand env fails
at reset (``assert joint_type in (mjJNT_HINGE, mjJNT_SLIDE)``) and ``reset_mocap_welds`` silently finds no weld.

The fix gives that module (and only it) a view of ``mujoco`` whose ``mjtJoint`` / ``mjtEq`` are plain integers;
everything else is the real ``mujoco``. It changes nothing where the enums still compare equal (mujoco <= 3.11).
"""

from __future__ import annotations

import types

import gymnasium as gym
import numpy as np

_PATCHED_ENUMS = ("mjtJoint", "mjtEq")


def enums_compare_with_numpy() -> bool:
    import mujoco

    return bool(mujoco.mjtJoint.mjJNT_HINGE == np.int32(int(mujoco.mjtJoint.mjJNT_HINGE)))


def _int_enum(enum) -> types.SimpleNamespace:
    return types.SimpleNamespace(**{name: int(member) for name, member in enum.__members__.items()})


class _MujocoWithIntEnums(types.ModuleType):
    """``mujoco`` as seen by gymnasium-robotics' utilities: the joint and equality enums as ints."""

    def __init__(self, mujoco):
        super().__init__("mujoco")
        self._mujoco = mujoco
        for name in _PATCHED_ENUMS:
            setattr(self, name, _int_enum(getattr(mujoco, name)))

    def __getattr__(self, name):  # everything not patched is the real module's
        return getattr(self._mujoco, name)


def patch_gymnasium_robotics() -> bool:
    """Apply the fix if this mujoco needs it (idempotent); return whether the utilities now use it."""
    import mujoco
    from gymnasium_robotics.utils import mujoco_utils

    if isinstance(mujoco_utils.mujoco, _MujocoWithIntEnums):
        return True
    if enums_compare_with_numpy():
        return False
    mujoco_utils.mujoco = _MujocoWithIntEnums(mujoco)
    return True


def make_robotics_env(gym_id: str, render_mode: str | None, visualization_size: int, purpose: str) -> gym.Env:
    """The bare gymnasium-robotics env ``gym_id`` (its model, data and goal; none of its wrappers, so this
    package's own step limit replaces the registered one) on any mujoco this package supports. ``purpose`` names
    what needs it in the error that asks for the ``robotics`` extra."""
    from ..extras import require

    gymnasium_robotics = require("gymnasium_robotics", purpose)
    patch_gymnasium_robotics()
    gym.register_envs(gymnasium_robotics)
    kwargs = {"width": visualization_size, "height": visualization_size} if render_mode else {}
    return gym.make(gym_id, render_mode=render_mode, disable_env_checker=True, **kwargs).unwrapped
