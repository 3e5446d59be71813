"""Scripted controllers for the tactile grasp task (``lerobot_tdp.envs.tactile_grasp``).

``TactileGraspExpert`` reads touch: it closes gently until both pads register contact, then lifts in small
steps; the faster the pads' slip channels say the box slides, the more it raises the squeeze and the less it
rises, so it settles just above the force that holds each box. Both responses are continuous in the slip speed
(a squeeze ratio of 1 + ``slip_gain`` per cm/s above 0.5 cm/s, at most +15 % a tick; the rise fades to 0 at
2 cm/s): a bang-bang threshold made the demonstrated action jump between nearly identical observations, which a
learned policy can only average, and that average (a squeeze that creeps up while nothing slips) crushes the box.

``slip_gain`` = 0.3 (the cap is reached at 1 cm/s). The first version used 0.05: its squeeze found a heavy box's
holding force so slowly that the pads slid 8 mm up the resting box and it went back down to re-grasp, 1.15 times
an episode (60 seeds). A re-grasp drives the hand down with the pads slipping and the squeeze held, so in those
demonstrations a slip reading meant "squeeze up" or "hold", and the policy trained on them answered slip with a
third to a half of the expert's squeeze rate and kept rising over a box left on the table (README, tactile step
14). At 0.3, on validation seeds 50000–50199: one re-grasp and one crush in 200 episodes (99 % clean, 100 %
disturbed), 132 ticks to success on average instead of 181. ``--expert_options='{"slip_gain": 0.05}'`` (of
``lerobot-tdp-collect``) makes the first version's demonstrations.
Privileged state is used only for the box's position (approach) and its height (whether it still rests on the
table). It never sees mass, friction or crush force.

``close_rate`` > 0 closes in a way a policy can observe: the squeeze rises by that many signed-log units a tick,
from the open force, until both pads touch, and the lift starts from the squeeze reached. The default (0) moves the
command to the touch force (0.3 N) at the env's largest rate and holds it until the pads touch, which happens
6-8 ticks later: the rate drops from +0.25 to 0 at a moment nothing in the observation marks (the command itself
is hidden from ``tdp`` against copycat), and a learned policy squeezes on through it (README, tactile step 24).
``open_force`` (−2 N by default) is the squeeze that holds the fingers open; at ``open_force`` = −0.1 N and
``close_rate`` = 0.075 the close takes 30 ticks (29-31) and touches at 0.38 N (0.34-0.41), on validation seeds
50000-50199 99.0 / 100 % (clean / disturbed) in 133 ticks against the default's 99.5 / 100 % in 132. A policy
trained on it closes as it does, and crushes as often (README, tactile step 25).

``FixedForceGrasp`` is the tactile-blind baseline: the same motion with one constant squeeze force.
"""

from __future__ import annotations

import numpy as np

GRASP_Z = 0.035  # hand height at which the pads straddle the box
LIFT_TARGET = 0.075  # m above the grasp height the hand heads to (success needs 0.05 of box lift)
DESCEND_STEP = 0.0025  # m per tick
LIFT_STEP = 0.001  # m per tick
OPEN_FORCE = -2.0  # N
TOUCH_FORCE = 0.3  # N used to close onto the box
SLIP_DEADBAND = 0.5  # cm/s of mean taxel slip below which the box counts as held (contact jitter reads ~0.3)
SLIP_GAIN = 0.3  # squeeze increase per tick per cm/s of slip above the dead band (0.05 in the first version)
MAX_SQUEEZE_STEP = 0.15  # at most +15 % squeeze per tick
SLIP_STOP = 2.0  # cm/s of slip at which the hand stops rising (it rises at full speed with no slip)
ON_TABLE = 0.002  # m of lift below which the box is still resting on the table
SETTLE_TICKS = 1  # ticks of contact before lifting (a longer wait is a timer the policy cannot observe)
REGRASP_RISE = 0.008  # m the pads may slide up a resting box before the hand re-grasps it lower


class _GraspMotion:
    """Approach → close → lift, shared by the expert and the blind baseline; subclasses choose the force.

    ``follow_command`` (DAgger, set by ``lerobot-tdp-collect --dagger_policy_path``): another controller's
    actions are executed, so each tick starts from the command it reached (hand height and, where the squeeze
    is being changed step by step, the squeeze) instead of this controller's own last target: the recorded
    action is what the expert would do from the state the policy drove to. Its phase follows the state too: a
    re-grasp (pads slid up a resting box) ends once the box is off the table, where the expert's own re-grasp
    ends at the grasp height, which a policy lifting on may never reach (README, tactile step 26: the first
    DAgger collection stayed in the re-grasp, labelling "go down, ignore slip", on 16 % of the driven ticks). In
    the default close a squeeze the policy raised past the touch force is held, where the expert's own close
    only ever rises to it (step 29: labels version 2 lowered it on 5 % of the driven squeezing ticks)."""

    follow_command = False

    def __init__(self, noise_std: float = 0.0, open_force: float = OPEN_FORCE):
        if not open_force < 0:
            raise ValueError(f"open_force must be < 0 N (it holds the fingers open), got {open_force}.")
        self.noise_std = noise_std
        self.open_force = float(open_force)
        self.reset()

    def reset(self, seed: int | None = None):
        self.rng = np.random.default_rng(seed)
        self.phase = "approach"
        self.z_target = None
        self.contact_ticks = 0

    def act(self, env) -> np.ndarray:
        """Next action for the unwrapped TactileGraspEnv ``env``: the target [x, y, z, squeeze] in its "target"
        action mode, the rates towards it in "rate" mode."""
        x, y = env.hidden.xy
        hand_z = float(env.data.qpos[env._hand_qpos[2]])
        if self.follow_command:
            self.z_target = float(env.command[2])
            self.follow(env)
            if self.phase == "regrasp" and env.lift >= ON_TABLE:
                self.phase = "lift"
        if self.z_target is None:
            self.z_target = hand_z
        grip = self.open_force
        if self.phase == "approach":
            self.z_target = max(GRASP_Z, self.z_target - DESCEND_STEP)
            if self.z_target == GRASP_Z and abs(hand_z - GRASP_Z) < 0.002:
                self.phase = "close"
        if self.phase == "close":
            grip = self.closing_force()
            self.contact_ticks = self.contact_ticks + 1 if env.both_pads_touch() else 0
            if self.contact_ticks >= SETTLE_TICKS:
                self.phase = "lift"
        if self.phase == "regrasp":  # pads slid up a resting box: go back down before lifting again
            grip = self.closing_force()
            self.z_target = GRASP_Z
            if abs(hand_z - GRASP_Z) < 0.001:
                self.phase = "lift"
        elif self.phase == "lift":
            grip, rise = self.lifting_force(env)
            self.z_target = min(GRASP_Z + LIFT_TARGET, self.z_target + LIFT_STEP * rise)
            if env.lift < ON_TABLE and hand_z > GRASP_Z + REGRASP_RISE:
                self.phase = "regrasp"
        xyz = np.array([x, y, self.z_target]) + self.rng.normal(0.0, self.noise_std, 3) * [1, 1, 0.5]
        return env.action_for([*xyz, grip])  # the target itself, or the rates that move the command there

    def follow(self, env) -> None:
        """Take over the squeeze the other controller commanded (``follow_command``); a fixed force has none."""

    def closing_force(self) -> float:
        raise NotImplementedError

    def lifting_force(self, env) -> tuple[float, float]:
        """(squeeze force, fraction of the full rise step to take this tick) during the lift."""
        raise NotImplementedError


class TactileGraspExpert(_GraspMotion):
    """``ease_rate`` > 0: while the lifted box does not slip, the held squeeze is lowered by that fraction a tick
    (down to the touch force) until the pads slip again, so the squeeze hunts the force that just holds the box
    and the demonstrations show a squeeze above it being eased; 0 (the default) never lowers a held squeeze."""

    def __init__(
        self,
        slip_gain: float = SLIP_GAIN,
        ease_rate: float = 0.0,
        close_rate: float = 0.0,
        open_force: float = OPEN_FORCE,
        noise_std: float = 0.0,
    ):
        if not slip_gain > 0:
            raise ValueError(f"slip_gain must be > 0 (squeeze increase per tick per cm/s of slip), got {slip_gain}.")
        if not 0 <= ease_rate < 1:
            raise ValueError(
                f"ease_rate must be in [0, 1) (squeeze fraction eased a tick without slip), got {ease_rate}."
            )
        from ..envs.tactile_grasp import SQUEEZE_RATE_MAX  # here: that module imports this one's defaults

        if not 0 <= close_rate <= SQUEEZE_RATE_MAX:
            raise ValueError(
                f"close_rate must be in [0, {SQUEEZE_RATE_MAX}] (signed-log squeeze increase a tick while closing; "
                f"0 = straight to the touch force), got {close_rate}."
            )
        self.slip_gain = float(slip_gain)
        self.ease_rate = float(ease_rate)
        self.close_rate = float(close_rate)
        super().__init__(noise_std, open_force)

    def reset(self, seed: int | None = None):
        super().reset(seed)
        self.force = TOUCH_FORCE if self.close_rate == 0 else self.open_force

    def follow(self, env) -> None:
        command = float(env.command[3])
        if self.phase in ("lift", "regrasp") or (self.phase == "close" and self.close_rate > 0):
            self.force = command
        elif self.phase == "close":
            # The default close moves the command up to the touch force; a squeeze the policy already raised past
            # it is held, not lowered back (the expert never lowers a squeeze on the box: README, tactile step 29).
            self.force = max(TOUCH_FORCE, command)

    def closing_force(self) -> float:
        if self.close_rate > 0 and self.phase == "close":
            from ..envs.tactile_grasp import squeeze_exp, squeeze_log

            self.force = squeeze_exp(squeeze_log(self.force) + self.close_rate)
        return self.force

    def lifting_force(self, env) -> tuple[float, float]:
        if self.follow_command:  # also on the tick the close hands over to the lift
            self.force = float(env.command[3])
        slip = env.slip_speed()
        if slip < SLIP_DEADBAND and env.lift >= ON_TABLE:
            self.force = max(TOUCH_FORCE, self.force * (1.0 - self.ease_rate))
        else:
            self.force = min(
                self.force * (1.0 + min(MAX_SQUEEZE_STEP, self.slip_gain * max(0.0, slip - SLIP_DEADBAND))), 20.0
            )
        return self.force, float(np.clip(1.0 - slip / SLIP_STOP, 0.0, 1.0))


class FixedForceGrasp(_GraspMotion):
    """Tactile-blind: squeezes with ``force`` newtons throughout and lifts at the same pace as the expert."""

    def __init__(self, force: float, noise_std: float = 0.0):
        self.fixed_force = force
        super().__init__(noise_std)

    def closing_force(self) -> float:
        return self.fixed_force

    def lifting_force(self, env) -> tuple[float, float]:
        return self.fixed_force, 1.0
