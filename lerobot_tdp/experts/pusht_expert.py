"""A privileged planning expert for gym-pusht: push primitives chosen by cross-entropy search on an exact
physics copy of the scene.

gym-pusht's block is frictionless and quasi-static (``space.damping = 0`` zeroes its velocity every
substep): it moves only while the agent pushes it. So a push that starts out of contact can be predicted
exactly by a fresh pymunk space with the same geometry, and a planner can try a few hundred pushes per
decision. Each decision:

1. **Search** a push primitive (contact point along the T outline, direction offset from the inward normal,
   push length), scored by the log decrease of the pose cost per step spent (approach + push + settle).
2. **Approach** the start point along a path that skirts the block (the T inflated by a margin).
3. On arrival, **re-optimise** the push around the plan from the exact current agent state and execute it
   open-loop, then **back off** and decide again.

Cost: mean squared distance between points spread along the block outline and the same points on the goal
T (smooth, no symmetry). Per-episode speed randomisation and small action noise give varied demonstrations.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import pymunk
import shapely.geometry as sg
from gym_pusht.envs.pusht import PushTEnv

AGENT_RADIUS = 15.0
GOAL_POSE = np.array([256.0, 256.0, math.pi / 4])
# The T in the block's local frame (pymunk coordinates): a 120×30 bar and a 30×90 stem below it.
T_OUTLINE = np.array([(-60, 0), (60, 0), (60, 30), (15, 30), (15, 120), (-15, 120), (-15, 30), (-60, 30)], float)
WORKSPACE = (AGENT_RADIUS + 8.0, 512.0 - AGENT_RADIUS - 8.0)  # walls sit at 5 and 506


def _outline_geometry(outline: np.ndarray):
    """Edges, cumulative arc length and outward unit normals of a closed polygon."""
    starts, ends = outline, np.roll(outline, -1, axis=0)
    edges = ends - starts
    lengths = np.linalg.norm(edges, axis=1)
    signed_area = 0.5 * np.sum(starts[:, 0] * ends[:, 1] - ends[:, 0] * starts[:, 1])
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / lengths[:, None]
    if signed_area < 0:  # clockwise: flip so normals point outward
        normals = -normals
    return starts, edges, lengths, np.concatenate([[0.0], np.cumsum(lengths)]), normals


_STARTS, _EDGES, _LENGTHS, _ARC, _NORMALS = _outline_geometry(T_OUTLINE)
PERIMETER = float(_ARC[-1])


def outline_points(num_points: int = 44) -> np.ndarray:
    """(N, 2) points evenly spaced along the T outline, local frame."""
    return np.array([point_on_outline(s)[0] for s in np.linspace(0, PERIMETER, num_points, endpoint=False)])


def point_on_outline(arc: float) -> tuple[np.ndarray, np.ndarray]:
    """Local point at arc length ``arc`` along the outline and the outward normal of its edge."""
    arc = arc % PERIMETER
    edge = min(int(np.searchsorted(_ARC, arc, side="right") - 1), len(_LENGTHS) - 1)
    frac = (arc - _ARC[edge]) / _LENGTHS[edge]
    return _STARTS[edge] + frac * _EDGES[edge], _NORMALS[edge]


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def to_world(pose: np.ndarray, local: np.ndarray) -> np.ndarray:
    return np.asarray(pose[:2]) + local @ _rotation(pose[2]).T


_COST_POINTS = outline_points()
_GOAL_POINTS = to_world(GOAL_POSE, _COST_POINTS)


def pose_cost(block_pose: np.ndarray) -> float:
    """Mean squared distance (px²) of the outline points between the block pose and the goal pose."""
    return float(np.mean(np.sum((to_world(block_pose, _COST_POINTS) - _GOAL_POINTS) ** 2, axis=1)))


def block_polygon(block_pose: np.ndarray) -> sg.Polygon:
    return sg.Polygon(to_world(block_pose, T_OUTLINE))


class PushTPhysics:
    """A physics-only copy of gym-pusht's scene (walls, kinematic agent, T block) with its PD step."""

    def __init__(self, dt: float = 0.01, substeps: int = 10, kp: float = 100.0, kv: float = 20.0):
        self.dt, self.substeps, self.kp, self.kv = dt, substeps, kp, kv
        self.space = pymunk.Space()
        self.space.gravity = 0, 0
        self.space.damping = 0.0
        self.space.add(
            PushTEnv.add_segment(self.space, (5, 506), (5, 5), 2),
            PushTEnv.add_segment(self.space, (5, 5), (506, 5), 2),
            PushTEnv.add_segment(self.space, (506, 5), (506, 506), 2),
            PushTEnv.add_segment(self.space, (5, 506), (506, 506), 2),
        )
        self.agent = PushTEnv.add_circle(self.space, (256, 400), AGENT_RADIUS)
        self.block, _ = PushTEnv.add_tee(self.space, (256, 300), 0)

    def set_state(self, agent_pos, agent_vel, block_pose) -> None:
        self.agent.position = tuple(map(float, agent_pos))
        self.agent.velocity = tuple(map(float, agent_vel))
        # pymunk turns a body about its centre of gravity: set the angle first, then the origin's position.
        self.block.angle = float(block_pose[2])
        self.block.position = (float(block_pose[0]), float(block_pose[1]))
        self.block.velocity = (0.0, 0.0)
        self.block.angular_velocity = 0.0

    def step(self, target) -> None:
        target = pymunk.Vec2d(float(target[0]), float(target[1]))
        for _ in range(self.substeps):
            self.agent.velocity += (self.kp * (target - self.agent.position) - self.kv * self.agent.velocity) * self.dt
            self.space.step(self.dt)

    @property
    def block_pose(self) -> np.ndarray:
        return np.array([self.block.position.x, self.block.position.y, self.block.angle])


@dataclass
class Push:
    """A push primitive: contact at arc length ``arc`` of the outline, direction rotated ``offset`` rad from
    the inward normal, ``length`` px of travel past first contact."""

    arc: float
    offset: float
    length: float

    def vector(self) -> np.ndarray:
        return np.array([self.arc, self.offset, self.length])

    @staticmethod
    def from_vector(v: np.ndarray, max_length: float) -> Push:
        return Push(float(v[0]) % PERIMETER, float(np.clip(v[1], -0.7, 0.7)), float(np.clip(v[2], 2.0, max_length)))


class PushTExpert:
    """Per-step expert: ``reset(seed)`` then ``act(env)`` with the unwrapped gym-pusht env each step."""

    standoff = 5.0  # px between the agent's rim and the contact point at the push start
    approach_margin = 24.0  # px by which the T is inflated for the approach path
    settle_steps = 2  # steps the target is held at the push end
    backoff = 12.0  # px the target retreats along the push after it
    n_random, n_refine, n_elite, refine_rounds = 96, 48, 8, 2

    def __init__(self, travel_speed=(13.0, 17.0), push_speed=(6.5, 9.0), action_noise_std=1.5):
        self.travel_speed_range = travel_speed
        self.push_speed_range = push_speed
        self.action_noise_std = action_noise_std
        self.reset(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.travel_speed = float(self.rng.uniform(*self.travel_speed_range))
        self.push_speed = float(self.rng.uniform(*self.push_speed_range))
        self._queue: deque[np.ndarray] = deque()
        self._pending_push: Push | None = None
        self._last_target: np.ndarray | None = None

    # ---- control loop ------------------------------------------------------------------------------
    def act(self, env: PushTEnv) -> np.ndarray:
        """Next action (target xy, float32) for the unwrapped env's current state."""
        agent_pos, agent_vel, block_pose = _env_state(env)
        if self._last_target is None:
            self._last_target = agent_pos.copy()
        if not self._queue:
            if self._pending_push is not None:  # arrived: re-optimise the push from the exact state
                push = self._refine(self._pending_push, agent_pos, agent_vel, block_pose)
                self._queue.extend(self._push_targets(push, block_pose, self._last_target))
                self._pending_push = None
            else:
                push = self._search(block_pose)
                start = self._start_point(push, block_pose)
                self._queue.extend(self._approach_targets(self._last_target, start, block_pose))
                self._pending_push = push
                if not self._queue:  # already there
                    return self.act(env)
        target = self._queue.popleft()
        self._last_target = target
        noisy = target + self.rng.normal(0.0, self.action_noise_std, 2)
        return np.clip(noisy, *WORKSPACE).astype(np.float32)

    # ---- push geometry -----------------------------------------------------------------------------
    def _max_length(self, block_pose) -> float:
        return 20.0 if pose_cost(block_pose) < 30.0**2 else 60.0

    def _contact(self, push: Push, block_pose):
        local, normal = point_on_outline(push.arc)
        rot = _rotation(block_pose[2])
        contact = to_world(block_pose, local[None])[0]
        outward = rot @ normal
        direction = _rotation(push.offset) @ (-outward)
        return contact, outward, direction

    def _start_point(self, push: Push, block_pose) -> np.ndarray:
        contact, outward, _ = self._contact(push, block_pose)
        return contact + (AGENT_RADIUS + self.standoff) * outward

    def _push_targets(self, push: Push, block_pose, start) -> list[np.ndarray]:
        _, _, direction = self._contact(push, block_pose)
        travel = self.standoff + push.length
        n = max(1, math.ceil(travel / self.push_speed))
        path = [start + direction * travel * (i + 1) / n for i in range(n)]
        path += [path[-1]] * self.settle_steps
        path.append(path[-1] - direction * self.backoff)
        return [np.clip(p, *WORKSPACE) for p in path]

    def _start_is_free(self, start, block_pose) -> bool:
        inside = WORKSPACE[0] <= start[0] <= WORKSPACE[1] and WORKSPACE[0] <= start[1] <= WORKSPACE[1]
        return inside and block_polygon(block_pose).distance(sg.Point(start)) >= AGENT_RADIUS + 2.0

    # ---- approach ------------------------------------------------------------------------------------
    def _approach_path(self, origin, start, block_pose) -> list[np.ndarray]:
        """Waypoints from ``origin`` to ``start`` that skirt the inflated block."""
        polygon = block_polygon(block_pose)
        inflated = polygon.buffer(self.approach_margin)
        ring = inflated.exterior
        away = start - _nearest(polygon, start)
        entry = start + 12.0 * away / max(np.linalg.norm(away), 1e-6)  # come in along the contact normal
        if not sg.LineString([origin, entry]).intersects(inflated) or sg.Point(origin).distance(sg.Point(entry)) < 1e-6:
            return [origin, entry, start]
        d0, d1 = ring.project(sg.Point(origin)), ring.project(sg.Point(entry))
        forward = (d1 - d0) % ring.length
        backward = ring.length - forward
        sign, span = (1.0, forward) if forward <= backward else (-1.0, backward)
        n = max(2, math.ceil(span / 8.0))
        around = [np.array(ring.interpolate((d0 + sign * span * i / n) % ring.length).coords[0]) for i in range(n + 1)]
        return [origin, *around, entry, start]

    def _approach_targets(self, origin, start, block_pose) -> list[np.ndarray]:
        return _resample(self._approach_path(origin, start, block_pose), self.travel_speed)

    def _approach_steps(self, origin, start, block_pose) -> int:
        return len(self._approach_targets(origin, start, block_pose))

    # ---- search ------------------------------------------------------------------------------------
    def _score(self, push: Push, sim: PushTPhysics, block_pose, cost0, approach_steps, agent_state=None) -> float:
        start = self._start_point(push, block_pose)
        if not self._start_is_free(start, block_pose):
            return -np.inf
        pos, vel = agent_state if agent_state is not None else (start, np.zeros(2))
        sim.set_state(pos, vel, block_pose)
        targets = self._push_targets(push, block_pose, start)
        for target in targets[:-1]:  # the back-off step does not move the block
            sim.step(target)
        cost = max(pose_cost(sim.block_pose), 1e-3)
        steps = (
            approach_steps if approach_steps is not None else self._approach_steps(self._last_target, start, block_pose)
        )
        return (math.log(cost0) - math.log(cost)) / (steps + len(targets) + 4)

    def _search(self, block_pose) -> Push:
        sim, cost0 = PushTPhysics(), max(pose_cost(block_pose), 1e-3)
        max_len = self._max_length(block_pose)
        pool = [
            Push(self.rng.uniform(0, PERIMETER), self.rng.uniform(-0.7, 0.7), self.rng.uniform(2.0, max_len))
            for _ in range(self.n_random)
        ]
        return self._cem(pool, sim, block_pose, cost0, max_len, approach_steps=None)

    def _refine(self, push: Push, agent_pos, agent_vel, block_pose) -> Push:
        """Re-optimise around ``push`` from the exact agent state (the target now sits at the start point)."""
        sim, cost0 = PushTPhysics(), max(pose_cost(block_pose), 1e-3)
        max_len = self._max_length(block_pose)
        state = (agent_pos, agent_vel)
        base = push.vector()
        pool = [push] + [
            Push.from_vector(base + self.rng.normal(0, [6.0, 0.1, 4.0]), max_len) for _ in range(self.n_refine - 1)
        ]

        def score(p: Push) -> float:
            # Keep the start where the target already is; only direction and length may change.
            p = Push(push.arc, p.offset, p.length)
            return self._score(p, sim, block_pose, cost0, approach_steps=0, agent_state=state)

        best = max(pool, key=score)
        return Push(push.arc, best.offset, best.length)

    def _cem(self, pool, sim, block_pose, cost0, max_len, approach_steps) -> Push:
        scored = [(self._score(p, sim, block_pose, cost0, approach_steps), i, p) for i, p in enumerate(pool)]
        for _ in range(self.refine_rounds):
            elite = [p for _, _, p in sorted(scored, key=lambda t: (-t[0], t[1]))[: self.n_elite]]
            vecs = np.array([p.vector() for p in elite])
            std = np.maximum(vecs.std(axis=0), [4.0, 0.05, 2.0])
            mean = vecs[0]
            children = [Push.from_vector(mean + self.rng.normal(0, std), max_len) for _ in range(self.n_refine)]
            offset = len(scored)
            scored += [
                (self._score(p, sim, block_pose, cost0, approach_steps), offset + i, p) for i, p in enumerate(children)
            ]
        return max(scored, key=lambda t: (t[0], -t[1]))[2]


def _env_state(env: PushTEnv):
    return (
        np.array(env.agent.position),
        np.array(env.agent.velocity),
        np.array([env.block.position.x, env.block.position.y, env.block.angle]),
    )


def _nearest(polygon: sg.Polygon, point: np.ndarray) -> np.ndarray:
    return np.array(polygon.exterior.interpolate(polygon.exterior.project(sg.Point(point))).coords[0])


def _resample(waypoints: list[np.ndarray], spacing: float) -> list[np.ndarray]:
    """Points every ``spacing`` px along a polyline, ending exactly at its last waypoint."""
    pts = [np.asarray(p, float) for p in waypoints]
    seg = [np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True)]
    total = float(sum(seg))
    if total < 1e-6:
        return []
    n = max(1, math.ceil(total / spacing))
    out, cum = [], np.concatenate([[0.0], np.cumsum(seg)])
    for i in range(1, n + 1):
        d = total * i / n
        k = min(int(np.searchsorted(cum, d, side="right") - 1), len(seg) - 1)
        frac = 0.0 if seg[k] < 1e-9 else (d - cum[k]) / seg[k]
        out.append(np.clip(pts[k] + frac * (pts[k + 1] - pts[k]), *WORKSPACE))
    return out
