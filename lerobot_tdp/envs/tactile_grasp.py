"""Fragile grasp-and-lift in MuJoCo, where the grip force must be found by touch.

A slide gripper (hand x/y/z position-controlled, two coupled fingers squeezed by a force motor) must lift a
box by 5 cm. Each episode hides the box's mass, friction and crush force: the squeeze force that holds it is
``F_req = m·g / (2·μ)`` (two pads, Coulomb friction), and the box is crushed, ending the episode as a failure,
if the commanded squeeze ever exceeds ``crush = F_req · U(1.5, 2.8)``. No fixed force works for most boxes;
a slip-reactive grip does. Both finger pads carry MuJoCo's dense ``tactile`` sensor (penetration depth and two
tangential slip velocities per taxel).

Gymnasium id ``lerobot_tdp/TactileGrasp-v0`` (registered on ``import lerobot_tdp``). Observation keys are the
ones LeRobot's ``preprocess_observation`` maps: ``agent_pos`` → ``observation.state`` (8: hand xyz, hand
velocity xyz, finger closure, squeeze force), ``tactile`` → ``observation.tactile`` (2 pads × 3 channels ×
taxels; 2 × 3 × 16 × 24 = 2,304 by default; depth in mm, slip in cm/s), and with ``obs_type="pixels_agent_pos"``
``pixels`` → ``observation.images.top`` / ``observation.images.wrist`` (RGB, rendered headless with EGL).
``environment_state`` → ``observation.environment_state``: the box's position on the table (x, y), as measured
before the grasp (it does not follow the box once it moves, so it says nothing about slip). The hand must be
centred on the box to within a few millimetres (the expert, sent to the table's centre instead, lifts 8 of 60),
so a policy needs it; LeRobot's Diffusion Policy needs an environment state or a camera anyway. With
``environment_state="object_tactile"`` the tactile vector is appended to it instead of coming separately (what
DP, which reads no other low-dimensional input, needs to be given touch).
Action (4), ``action_mode="rate"`` (the default): hand target x, y, z (m) and the squeeze rate (signed-log units
per tick: the squeeze command F becomes sign·s·(e^{|slog(F) + rate|} − 1), slog(F) = sign(F) ln(1 + |F|/s),
s = 0.1 N; +0.05 ≈ +5 %); the env integrates the squeeze, and the state reports it (``grip_force``).
``action_mode="target"``: hand target x, y, z (m) and the squeeze force (N; negative opens the fingers) directly.
Why a rate for the squeeze: a grasp holds a force it found earlier, so with an absolute force a learned policy
must reproduce its own last command to a fraction of a percent every tick, and any bias compounds (measured: a
behaviour-cloned MLP with a training loss of 3e-4 crushed 30 of 30 boxes); as a rate, holding is 0 and slip
drives the squeeze directly. Why not for the hand: as a z rate, the learned policy's smoothed stop overshot the
grasp height by ~14 mm and pressed the fingers onto the table (6 of 8 validation episodes never lifted).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..dataset_tools import tactile_feature
from ..experts.tactile_grasp_expert import OPEN_FORCE, SLIP_GAIN
from .tasks import PerturbationBursts, Task, record_expert_episode

try:  # the [tactile] extra; the constants and helpers below (what TactileGraspEnvConfig reads) work without it
    import mujoco
except ImportError:
    mujoco = None

TASK_DESCRIPTION = "Grasp the fragile box and lift it 5 cm without crushing it."
FPS = 50
SUBSTEPS = 10  # 10 × 2 ms physics steps per 20 ms control tick
MAX_EPISODE_STEPS = 300
OBS_TYPES = ("agent_pos", "pixels_agent_pos")
ACTION_MODES = ("rate", "target")
SQUEEZE_RATE_MAX = 0.25  # signed-log units per tick (+28 %: above the expert's slip response, which stays <= +15 %)
SQUEEZE_LOG_SCALE = 0.1  # N: the squeeze is linear below about this, logarithmic above
ENVIRONMENT_STATES = ("object", "object_tactile")  # what the observation's "environment_state" holds
CAMERAS = ("top", "wrist")
GRAVITY = 9.81
LIFT_SUCCESS = 0.05  # m the box must rise
HAND_HOME = np.array([0.0, 0.0, 0.10])
HAND_LOW = np.array([-0.08, -0.08, 0.0])
HAND_HIGH = np.array([0.08, 0.08, 0.16])
GRIP_RANGE = (-5.0, 20.0)  # N
PAD_HALF = (0.012, 0.02)  # taxel area half extents (m) along y (width) and z (height)
FINGER_OPEN_X = 0.045  # inner pad face |x| with the fingers fully open
DEPTH_SCALE = 1e3  # m → mm
SLIP_SCALE = 1e2  # m/s → cm/s


TACTILE_CHANNELS = ["depth_mm", "slip_a_cm_s", "slip_b_cm_s"]


def squeeze_log(force):
    """slog(F) = sign(F) ln(1 + |F| / s): the squeeze in the units of its rate."""
    return np.sign(force) * np.log1p(np.abs(force) / SQUEEZE_LOG_SCALE)


def squeeze_exp(value):
    """Inverse of ``squeeze_log``."""
    return np.sign(value) * SQUEEZE_LOG_SCALE * np.expm1(np.abs(value))


def tactile_dim(taxels: tuple[int, int]) -> int:
    """Length of ``observation.tactile``: 2 pads × 3 channels × the taxel grid."""
    return 2 * 3 * taxels[0] * taxels[1]


def tactile_layout(taxels: tuple[int, int]) -> tuple[int, int, int, int]:
    """(pads, channels, rows, cols) of the flat ``observation.tactile``, in the order it is flattened."""
    return (2, len(TACTILE_CHANNELS), taxels[1], taxels[0])


@dataclass(frozen=True)
class HiddenObject:
    """Per-episode box parameters a policy cannot observe directly."""

    mass: float  # kg
    friction: float  # sliding friction coefficient (the pads' is lower, so this one governs)
    half_width: float  # m, half the box size along the closing axis
    crush_factor: float  # crush force / required force
    xy: tuple[float, float]  # initial box position
    pull_fraction: float  # disturbance: extra downward load as a fraction of m·g (0 without disturbance)
    pull_lift: float  # disturbance starts once the box is this high (m)

    @property
    def required_force(self) -> float:
        """Squeeze per pad that holds the box (and the disturbance's load) by friction: (1 + pull)·m·g / 2μ."""
        return (1.0 + self.pull_fraction) * self.mass * GRAVITY / (2.0 * self.friction)

    @property
    def crush_force(self) -> float:
        return self.crush_factor * self.required_force


def sample_hidden_object(rng: np.random.Generator, disturbance: bool) -> HiddenObject:
    """Draw a box. The disturbance's numbers are drawn in both modes so that the other fields match per seed."""
    mass = rng.uniform(0.05, 0.5)
    friction = rng.uniform(0.3, 1.0)
    half_width = rng.uniform(0.017, 0.023)
    crush_factor = rng.uniform(1.5, 2.8)
    xy = tuple(rng.uniform(-0.005, 0.005, size=2))
    pull_fraction = rng.uniform(0.15, 0.25)
    pull_lift = rng.uniform(0.01, 0.03)
    return HiddenObject(mass, friction, half_width, crush_factor, xy, pull_fraction if disturbance else 0.0, pull_lift)


def build_mjcf(taxels: tuple[int, int] = (16, 24), image_size: int = 96) -> str:
    """The scene. Taxel grids lie on non-colliding 'skin' geoms placed on the pads' inner faces: MuJoCo's
    tactile sensor puts the mesh vertices in the sensor geom's frame and reads while its body is in contact."""
    nw, nh = taxels
    # The compiled plate spans ±scale·(n−1)/n; choose scales so the taxels span the pad face exactly.
    sx, sy = PAD_HALF[0] * nw / (nw - 1), PAD_HALF[1] * nh / (nh - 1)
    pad = f'type="box" size="0.004 {PAD_HALF[0] + 0.002} {PAD_HALF[1] + 0.002}" friction="0.1 0.005 0.0001"'
    skin = f'type="box" size="0.0005 {PAD_HALF[0]} {PAD_HALF[1]}" contype="0" conaffinity="0" mass="0.001" group="3"'
    return f"""
<mujoco model="tactile_grasp">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" cone="elliptic" impratio="10" integrator="implicitfast"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="{image_size}" offheight="{image_size}"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <mesh name="taxels" builtin="plate" params="{nw} {nh}" scale="{sx:.6f} {sy:.6f} 1"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.75 0.75 0.72" rgb2="0.6 0.6 0.58" width="64" height="64"/>
    <material name="table" texture="grid" texrepeat="6 6"/>
  </asset>
  <worldbody>
    <geom name="table" type="plane" size="0.25 0.25 0.01" material="table"/>
    <camera name="top" pos="0.0 -0.36 0.19" xyaxes="1 0 0 0 0.35 0.94" fovy="42"/>
    <body name="object" pos="0 0 0.025">
      <freejoint name="object"/>
      <geom name="object" type="box" size="0.02 0.01 0.025" mass="0.2" friction="0.6 0.005 0.0001"
            rgba="0.85 0.35 0.2 1"/>
    </body>
    <body name="hand" gravcomp="1">
      <joint name="hand_x" type="slide" axis="1 0 0" damping="5"/>
      <joint name="hand_y" type="slide" axis="0 1 0" damping="5"/>
      <joint name="hand_z" type="slide" axis="0 0 1" damping="5"/>
      <geom name="palm" type="box" size="0.06 0.02 0.008" pos="0 0 0.045" mass="0.4" rgba="0.45 0.45 0.5 1"/>
      <camera name="wrist" pos="0 -0.075 0.075" xyaxes="1 0 0 0 0.45 0.89" fovy="75"/>
      <body name="finger_left" pos="{-FINGER_OPEN_X - 0.004} 0 0" gravcomp="1">
        <joint name="finger_left" type="slide" axis="1 0 0" range="0 0.03" damping="2"/>
        <geom name="pad_left" {pad} mass="0.05" rgba="0.2 0.2 0.22 1"/>
        <geom name="skin_left" {skin} pos="0.004 0 0"/>
      </body>
      <body name="finger_right" pos="{FINGER_OPEN_X + 0.004} 0 0" gravcomp="1">
        <joint name="finger_right" type="slide" axis="-1 0 0" range="0 0.03" damping="2"/>
        <geom name="pad_right" {pad} mass="0.05" rgba="0.2 0.2 0.22 1"/>
        <geom name="skin_right" {skin} pos="-0.004 0 0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="finger_left" joint2="finger_right" polycoef="0 1 0 0 0"/>
  </equality>
  <tendon>
    <fixed name="grip"><joint joint="finger_left" coef="1"/><joint joint="finger_right" coef="1"/></fixed>
  </tendon>
  <actuator>
    <position name="hand_x" joint="hand_x" kp="3000" kv="120" ctrlrange="{HAND_LOW[0]} {HAND_HIGH[0]}"/>
    <position name="hand_y" joint="hand_y" kp="3000" kv="120" ctrlrange="{HAND_LOW[1]} {HAND_HIGH[1]}"/>
    <position name="hand_z" joint="hand_z" kp="3000" kv="120" ctrlrange="{HAND_LOW[2]} {HAND_HIGH[2]}"/>
    <motor name="grip" tendon="grip" gear="1" ctrlrange="{GRIP_RANGE[0]} {GRIP_RANGE[1]}"/>
  </actuator>
  <sensor>
    <tactile name="tactile_left" geom="skin_left" mesh="taxels"/>
    <tactile name="tactile_right" geom="skin_right" mesh="taxels"/>
  </sensor>
</mujoco>
"""


class TactileGraspEnv(gym.Env):
    """See the module docstring. ``disturbance=True`` adds, once the box has risen ``pull_lift``, a constant
    downward pull of 15–25 % of its weight (the crush force scales with it, so the task stays feasible)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        obs_type: str = "agent_pos",
        render_mode: str | None = "rgb_array",
        image_size: int = 96,
        taxels: tuple[int, int] = (16, 24),
        disturbance: bool = False,
        visualization_size: int = 256,
        environment_state: str = "object",
        action_mode: str = "rate",
    ):
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type={obs_type!r} is not one of {OBS_TYPES}.")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}; only 'rgb_array' (or None) is supported.")
        if len(taxels) != 2 or min(taxels) < 2:
            raise ValueError(f"taxels must be two grid sizes >= 2, got {taxels}.")
        self.obs_type, self.render_mode, self.image_size = obs_type, render_mode, image_size
        self.taxels, self.disturbance, self.visualization_size = tuple(taxels), disturbance, visualization_size
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode={action_mode!r} is not one of {ACTION_MODES}.")
        self.action_mode = action_mode
        if environment_state not in ENVIRONMENT_STATES:
            raise ValueError(f"environment_state={environment_state!r} is not one of {ENVIRONMENT_STATES}.")
        # LeRobot maps the observation key "environment_state" to observation.environment_state.
        self.environment_state = environment_state
        self.tactile_obs_key = None if environment_state == "object_tactile" else "tactile"
        self.task = self.task_description = TASK_DESCRIPTION
        if mujoco is None:
            from ..extras import require

            require("mujoco", "The tactile grasp env")
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(self.taxels, max(image_size, visualization_size)))
        self.data = mujoco.MjData(self.model)
        self._ids()
        n_tactile = tactile_dim(self.taxels)
        n_env = 2 + (n_tactile if environment_state == "object_tactile" else 0)
        obs = {
            "agent_pos": spaces.Box(-np.inf, np.inf, (state_dim(action_mode),), np.float32),
            "environment_state": spaces.Box(-np.inf, np.inf, (n_env,), np.float32),
        }
        if self.tactile_obs_key is not None:
            obs["tactile"] = spaces.Box(-np.inf, np.inf, (n_tactile,), np.float32)
        if obs_type == "pixels_agent_pos":
            obs["pixels"] = spaces.Dict({c: spaces.Box(0, 255, (image_size, image_size, 3), np.uint8) for c in CAMERAS})
        self.observation_space = spaces.Dict(obs)
        self.command_low = np.array([*HAND_LOW, GRIP_RANGE[0]])
        self.command_high = np.array([*HAND_HIGH, GRIP_RANGE[1]])
        if action_mode == "rate":
            low = np.array([*HAND_LOW, -SQUEEZE_RATE_MAX], np.float32)
            high = np.array([*HAND_HIGH, SQUEEZE_RATE_MAX], np.float32)
        else:
            low, high = self.command_low.astype(np.float32), self.command_high.astype(np.float32)
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self._renderer: mujoco.Renderer | None = None
        self._viz_renderer: mujoco.Renderer | None = None
        self.hidden: HiddenObject | None = None

    def _ids(self):
        m = self.model
        self._object_body = m.body("object").id
        self._object_geom = m.geom("object").id
        self._unit_inertia = m.body_inertia[self._object_body].copy() / m.body_mass[self._object_body]
        self._object_qpos = m.jnt_qposadr[m.joint("object").id]
        self._hand_qpos = [m.jnt_qposadr[m.joint(n).id] for n in ("hand_x", "hand_y", "hand_z")]
        self._hand_qvel = [m.jnt_dofadr[m.joint(n).id] for n in ("hand_x", "hand_y", "hand_z")]
        self._finger_qpos = m.jnt_qposadr[m.joint("finger_left").id]
        self._pad_left, self._pad_right = m.geom("pad_left").id, m.geom("pad_right").id
        self._pad_geoms = {self._pad_left, self._pad_right}
        self._sensor_adr = [m.sensor(n).adr[0] for n in ("tactile_left", "tactile_right")]
        self._sensor_dim = int(m.sensor("tactile_left").dim[0])

    # --- gymnasium API -------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.hidden = sample_hidden_object(self.np_random, self.disturbance)
        hand_start = HAND_HOME + np.array([*self.np_random.uniform(-0.01, 0.01, 2), 0.0])
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        m.body_mass[self._object_body] = self.hidden.mass
        m.body_inertia[self._object_body] = self._unit_inertia * self.hidden.mass  # same shape, new mass
        m.geom_friction[self._object_geom, 0] = self.hidden.friction
        m.geom_size[self._object_geom, 0] = self.hidden.half_width
        m.geom_aabb[self._object_geom, 3:] = m.geom_size[self._object_geom]  # collision bounds follow the size
        m.geom_rbound[self._object_geom] = float(np.linalg.norm(m.geom_size[self._object_geom]))
        d.qpos[self._object_qpos : self._object_qpos + 3] = [*self.hidden.xy, 0.025]
        d.qpos[self._hand_qpos] = hand_start
        d.ctrl[:3] = hand_start
        d.ctrl[3] = GRIP_RANGE[0] / 5  # gently open
        mujoco.mj_forward(m, d)
        self._object_z0 = float(d.xpos[self._object_body, 2])
        self._peak_grip = 0.0
        self._pulling = False
        self._crushed = False
        return self._observation(), self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (4,):
            raise ValueError(f"action must have shape (4,) = [x, y, z, grip], got {action.shape}.")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action has non-finite values: {action}.")
        m, d = self.model, self.data
        d.ctrl[:] = self._command(np.clip(action, self.action_space.low, self.action_space.high))
        self._peak_grip = max(self._peak_grip, float(d.ctrl[3]))
        if self.disturbance and not self._pulling and self.lift >= self.hidden.pull_lift:
            self._pulling = True
            d.xfrc_applied[self._object_body, 2] = -self.hidden.pull_fraction * self.hidden.mass * GRAVITY
        # Sensors are computed on the last substep only (they are the costly part of a step).
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        mujoco.mj_step(m, d, nstep=SUBSTEPS - 1)
        m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        mujoco.mj_step(m, d)
        self._crushed = self._crushed or self._peak_grip > self.hidden.crush_force
        success = self.is_success
        terminated = success or self._crushed
        reward = 0.0 if self._crushed else float(np.clip(self.lift / LIFT_SUCCESS, 0.0, 1.0))
        return self._observation(), reward, terminated, False, self._info()

    def _command(self, action: np.ndarray) -> np.ndarray:
        """The actuator command an action gives: itself ("target"), or the hand target with the current squeeze
        moved by the rate ("rate")."""
        if self.action_mode == "target":
            return action
        squeeze = squeeze_exp(squeeze_log(self.data.ctrl[3]) + action[3])
        return np.clip([*action[:3], squeeze], self.command_low, self.command_high)

    def action_for(self, target: np.ndarray) -> np.ndarray:
        """The action that moves the command to ``target`` = [x, y, z (m), squeeze (N)] in this env's action mode
        (as closely as the rate limits allow in one tick): what the scripted controllers send."""
        target = np.asarray(target, dtype=np.float64)
        if self.action_mode == "target":
            return target.astype(np.float32)
        squeeze_rate = squeeze_log(target[3]) - squeeze_log(self.data.ctrl[3])
        action = [*target[:3], squeeze_rate]
        return np.clip(action, self.action_space.low, self.action_space.high).astype(np.float32)

    @property
    def command(self) -> np.ndarray:
        """The actuator command now: hand target x, y, z (m) and squeeze (N)."""
        return self.data.ctrl.copy()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._viz_renderer is None:
            self._viz_renderer = mujoco.Renderer(self.model, self.visualization_size, self.visualization_size)
        self._viz_renderer.update_scene(self.data, camera="top")
        return self._viz_renderer.render()

    def close(self):
        for r in (self._renderer, self._viz_renderer):
            if r is not None:
                r.close()
        self._renderer = self._viz_renderer = None

    # --- state ---------------------------------------------------------------------------------------
    @property
    def lift(self) -> float:
        return float(self.data.xpos[self._object_body, 2]) - self._object_z0

    @property
    def is_success(self) -> bool:
        return not self._crushed and self.lift >= LIFT_SUCCESS and self.both_pads_touch()

    def pad_contacts(self) -> tuple[bool, bool]:
        touching = set()
        for c in self.data.contact[: self.data.ncon]:
            pair = {int(c.geom1), int(c.geom2)}
            if self._object_geom in pair:
                touching |= pair & self._pad_geoms
        return self._pad_left in touching, self._pad_right in touching

    def both_pads_touch(self) -> bool:
        return all(self.pad_contacts())

    def tactile_readings(self) -> np.ndarray:
        """(2, 3, nh, nw): per pad, [depth (mm), slip_a (cm/s), slip_b (cm/s)] over the taxel grid."""
        n = self._sensor_dim // 3
        nw, nh = self.taxels
        pads = []
        for adr in self._sensor_adr:
            raw = self.data.sensordata[adr : adr + 3 * n].reshape(3, nh, nw)
            pads.append(raw * np.array([DEPTH_SCALE, SLIP_SCALE, SLIP_SCALE])[:, None, None])
        return np.stack(pads)

    def slip_speed(self) -> float:
        """Sliding speed (cm/s) of the box over the pads: per pad, the norm of the mean slip vector over the
        taxels in contact (averaging cancels the taxel-level jitter), then the mean over touching pads."""
        speeds = []
        for pad in self.tactile_readings():
            touching = pad[0] > 0
            if touching.any():
                speeds.append(float(np.hypot(pad[1][touching].mean(), pad[2][touching].mean())))
        return float(np.mean(speeds)) if speeds else 0.0

    def _proprio(self) -> np.ndarray:
        d = self.data
        closure = d.qpos[self._finger_qpos]
        state = [*d.qpos[self._hand_qpos], *d.qvel[self._hand_qvel], closure, d.ctrl[3]]
        return np.array(state, np.float32)

    def _observation(self) -> dict:
        tactile = self.tactile_readings().reshape(-1).astype(np.float32)
        box = np.asarray(self.hidden.xy, dtype=np.float32)  # where the box was put: constant over the episode
        obs = {"agent_pos": self._proprio()}
        if self.tactile_obs_key is None:
            obs["environment_state"] = np.concatenate([box, tactile])
        else:
            obs["environment_state"] = box
            obs["tactile"] = tactile
        if self.obs_type == "pixels_agent_pos":
            obs["pixels"] = self._camera_images()
        return obs

    def _camera_images(self) -> dict[str, np.ndarray]:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.image_size, self.image_size)
        images = {}
        for cam in CAMERAS:
            self._renderer.update_scene(self.data, camera=cam)
            images[cam] = self._renderer.render().copy()
        return images

    def _info(self) -> dict:
        return {
            "is_success": self.is_success,
            "crushed": self._crushed,
            "lift": self.lift,
            "peak_grip_force": self._peak_grip,
            "disturbed": self._pulling,
        }


# --- demonstrations (lerobot-tdp-collect --task=tactile_grasp) -------------------------------------------
COLLECT_OBS_TYPES = {"state": "agent_pos", "image": "pixels_agent_pos"}
STATE_NAMES = ["hand_x", "hand_y", "hand_z", "hand_vx", "hand_vy", "hand_vz", "finger_closure", "grip_force"]
ACTION_NAMES = {"target": ["target_x", "target_y", "target_z", "grip_force"],
                "rate": ["target_x", "target_y", "target_z", "squeeze_rate_log"]}  # fmt: skip


def state_dim(action_mode: str) -> int:
    return len(STATE_NAMES)


def state_names(action_mode: str) -> list[str]:
    return list(STATE_NAMES)


def observation_to_frame(obs: dict) -> dict[str, np.ndarray]:
    """Env observation → LeRobot dataset keys (as LeRobot's preprocess_observation maps them)."""
    frame = {
        "observation.state": np.asarray(obs["agent_pos"], dtype=np.float32),
        "observation.environment_state": np.asarray(obs["environment_state"], dtype=np.float32),
        "observation.tactile": np.asarray(obs["tactile"], dtype=np.float32),
    }
    for cam, image in obs.get("pixels", {}).items():
        frame[f"observation.images.{cam}"] = np.asarray(image, dtype=np.uint8)
    return frame


class TactileGraspTask(Task):
    name = "tactile_grasp"
    fps = FPS
    description = TASK_DESCRIPTION
    obs_types = tuple(COLLECT_OBS_TYPES)
    # A parameter added later must default to the behaviour before it: collections that do not record it are
    # read as made with its default.
    expert_defaults = {"slip_gain": SLIP_GAIN, "ease_rate": 0.0, "close_rate": 0.0, "open_force": OPEN_FORCE}
    supports_dagger = True

    def __init__(self, image_size: int = 96, taxels: tuple[int, int] = (16, 24), action_mode: str = "rate"):
        self.image_size, self.taxels, self.action_mode = image_size, taxels, action_mode

    def expert_parameters(self, options: dict[str, float] | None = None) -> dict[str, float]:
        from ..experts.tactile_grasp_expert import TactileGraspExpert

        parameters = super().expert_parameters(options)
        TactileGraspExpert(**parameters)  # its own checks (e.g. slip_gain > 0), before any episode runs
        return parameters

    def features(self, obs_type: str) -> dict:
        self.check_obs_type(obs_type)
        features = {
            "observation.state": {
                "dtype": "float32",
                "shape": (state_dim(self.action_mode),),
                "names": state_names(self.action_mode),
            },  # fmt: skip
            "observation.environment_state": {"dtype": "float32", "shape": (2,), "names": ["box_x", "box_y"]},
            "observation.tactile": tactile_feature(tactile_layout(self.taxels), TACTILE_CHANNELS),
            "action": {"dtype": "float32", "shape": (4,), "names": ACTION_NAMES[self.action_mode]},
        }
        if obs_type == "image":
            for cam in CAMERAS:
                features[f"observation.images.{cam}"] = {
                    "dtype": "image",
                    "shape": (self.image_size, self.image_size, 3),
                    "names": ["height", "width", "channel"],
                }
        return features

    def make_env(self, obs_type: str, disturbance: bool = False) -> TactileGraspEnv:
        return TactileGraspEnv(
            obs_type=COLLECT_OBS_TYPES[obs_type],
            image_size=self.image_size,
            taxels=self.taxels,
            disturbance=disturbance,
            action_mode=self.action_mode,
            render_mode=None,
        )

    def run_expert_episode(
        self,
        obs_type: str,
        seed: int,
        max_steps: int = MAX_EPISODE_STEPS,
        perturbation=None,
        expert_options: dict[str, float] | None = None,
        ticks_after_success: int = 0,
        driver=None,
        disturbance: bool = False,
    ):
        """Run the tactile expert from ``reset(seed=seed)`` until success, crush or ``max_steps`` steps; with a
        ``driver`` (DAgger) the policy's actions are executed and the expert labels each tick from the command the
        policy reached (``TactileGraspExpert.follow_command``). ``disturbance``: under the env's pull."""
        from ..experts.tactile_grasp_expert import TactileGraspExpert

        env = self.make_env(obs_type, disturbance=disturbance)
        expert = TactileGraspExpert(**self.expert_parameters(expert_options))
        expert.reset(seed)
        if driver is not None:
            expert.follow_command = True
            driver.reset(seed)
        perturb = (
            PerturbationBursts(
                perturbation, perturb_grasp if self.action_mode == "target" else perturb_grasp_rate, seed
            )
            if perturbation and perturbation.enabled
            else None
        )
        return record_expert_episode(
            env, lambda: expert.act(env), observation_to_frame, seed, max_steps, perturb, ticks_after_success, driver
        )


PERTURB_HAND_M = np.array([0.003, 0.003, 0.002])  # std of a burst's hand-target offset at scale 1
PERTURB_GRIP_LOG = 0.15  # std of a burst's log grip-force factor at scale 1


def perturb_grasp(rng: np.random.Generator, scale: float):
    """One burst: the hand target shifted by a seeded offset and a squeeze (not an opening) scaled by a seeded
    factor, inside the action bounds."""
    offset = rng.normal(0.0, PERTURB_HAND_M * scale)
    factor = float(np.exp(rng.normal(0.0, PERTURB_GRIP_LOG * scale)))

    def apply(action: np.ndarray) -> np.ndarray:
        out = np.array(action, dtype=np.float64)
        out[:3] = np.clip(out[:3] + offset, HAND_LOW, HAND_HIGH)
        if out[3] > 0:
            out[3] *= factor
        return out

    return apply


PERTURB_SQUEEZE_RATE = 0.03  # std of a burst's squeeze-rate offset (signed-log units per tick) at scale 1


def perturb_grasp_rate(rng: np.random.Generator, scale: float):
    """One burst in rate mode: the hand target shifted, and an offset added to the squeeze rate (so the squeeze
    drifts away from the expert's while the burst lasts)."""
    offset = rng.normal(0.0, [*PERTURB_HAND_M, PERTURB_SQUEEZE_RATE]) * scale

    def apply(action: np.ndarray) -> np.ndarray:
        out = np.array(action, dtype=np.float64) + offset
        out[:3] = np.clip(out[:3], HAND_LOW, HAND_HIGH)
        return out

    return apply
