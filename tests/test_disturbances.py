"""Seeded block kicks for reactivity tests, and the pusht_disturbed LeRobot env type."""

import numpy as np
import pytest
from lerobot.envs.configs import EnvConfig

from lerobot_tdp.envs.configs import PushtDisturbedEnv, make_kicked_pusht
from lerobot_tdp.envs.disturbances import ARENA, KickSchedule, goal_coverage, goal_distance
from lerobot_tdp.envs.pusht import make_pusht_env
from lerobot_tdp.experts.pusht_expert import GOAL_POSE, block_polygon

GYM_KWARGS = {"obs_type": "environment_state_agent_pos", "max_episode_steps": 300}


def _block_pose(env):
    u = env.unwrapped
    return np.array([u.block.position.x, u.block.position.y, u.block.angle])


def _rollout_kicks(seed, schedule=None, steps=60):
    env = make_kicked_pusht(GYM_KWARGS, schedule or KickSchedule(num_kicks=2, first_step=5, last_step=40))
    env.reset(seed=seed)
    hold = np.array(env.unwrapped.agent.position, dtype=np.float32)  # the agent stays put: only kicks move the block
    kicks, poses = [], [_block_pose(env)]
    for _ in range(steps):
        _, _, terminated, _, info = env.step(hold)
        poses.append(_block_pose(env))
        if "kick" in info:
            kicks.append(info["kick"])
        if terminated:
            break
    return kicks, np.array(poses)


def test_kicks_are_seeded():
    a, pa = _rollout_kicks(3)
    b, pb = _rollout_kicks(3)
    c, _ = _rollout_kicks(4)
    assert a == b and np.array_equal(pa, pb)
    assert len(a) == 2 and a != c


def test_kicks_move_and_turn_the_block_by_the_reported_amount():
    schedule = KickSchedule(num_kicks=2, first_step=5, last_step=40, min_displacement=30, max_displacement=40)
    kicks, poses = _rollout_kicks(11, schedule)
    assert [k["step"] for k in kicks] == sorted(k["step"] for k in kicks)
    for kick in kicks:
        before, after = poses[kick["step"]], poses[kick["step"] + 1]
        np.testing.assert_allclose(after[:2] - before[:2], kick["displacement"], atol=1e-6)
        np.testing.assert_allclose(after[2] - before[2], kick["rotation"], atol=1e-6)
        assert 30 - 1e-6 <= np.hypot(*kick["displacement"]) <= 40 + 1e-6
    still = np.ones(len(poses) - 1, dtype=bool)
    still[[k["step"] for k in kicks]] = False
    assert np.abs(np.diff(poses, axis=0)[still]).max() < 1e-6  # nothing else moved it


def test_kicks_away_from_the_goal_never_bring_the_block_nearer_it_and_any_direction_may():
    toward = 0
    for seed in range(8):
        for direction in ("away_from_goal", "any"):
            schedule = KickSchedule(num_kicks=3, first_step=1, last_step=30, direction=direction)
            kicks, poses = _rollout_kicks(seed, schedule, steps=35)
            for kick in kicks:
                before, after = poses[kick["step"]], poses[kick["step"] + 1]
                lo, hi = block_polygon(after).bounds[:2], block_polygon(after).bounds[2:]
                assert min(lo) >= ARENA[0] and max(hi) <= ARENA[1]  # inside the walls
                nearer = goal_distance(after) < goal_distance(before) or goal_coverage(after) > goal_coverage(before)
                assert not (direction == "away_from_goal" and nearer)
                toward += direction == "any" and nearer
    assert toward > 0  # the check above can fail: unconstrained kicks do bring the block nearer


def test_goal_coverage_is_gym_pushts():
    env = make_pusht_env("state")
    env.reset(seed=5)
    _, reward, _, _, info = env.step(np.array(env.unwrapped.agent.position, dtype=np.float32))
    assert goal_coverage(_block_pose(env)) == pytest.approx(info["coverage"], abs=1e-6)
    assert goal_coverage(GOAL_POSE) == pytest.approx(1.0)


def test_a_kick_with_no_acceptable_draw_is_skipped_and_counted():
    kicked = make_kicked_pusht(GYM_KWARGS, KickSchedule(num_kicks=1, first_step=0, last_step=0))
    kicked.reset(seed=2)
    kicked.unwrapped.block.position, kicked.unwrapped.block.angle = tuple(GOAL_POSE[:2] + 300.0), 0.0  # off the arena
    _, _, _, _, info = kicked.step(np.array(kicked.unwrapped.agent.position, dtype=np.float32))
    assert "kick" not in info and kicked.kicks == [] and kicked.kicks_skipped == 1


def test_initial_state_is_the_undisturbed_envs():
    kicked = make_kicked_pusht(GYM_KWARGS, KickSchedule())
    plain = make_pusht_env("state")
    obs_k, _ = kicked.reset(seed=21)
    obs_p, _ = plain.reset(seed=21)
    np.testing.assert_array_equal(obs_k["environment_state"], obs_p["environment_state"])


def test_invalid_schedules_are_rejected():
    with pytest.raises(ValueError, match="num_kicks"):
        KickSchedule(num_kicks=5, first_step=1, last_step=2)
    with pytest.raises(ValueError, match="min_displacement"):
        KickSchedule(min_displacement=10, max_displacement=5)
    with pytest.raises(ValueError, match="first_step"):
        PushtDisturbedEnv(kick_first_step=30, kick_last_step=10)
    with pytest.raises(ValueError, match="direction must be one of .*'towards'"):
        PushtDisturbedEnv(kick_direction="towards")


@pytest.mark.parametrize("use_async", [False, True])
def test_env_type_builds_batched_vector_envs(use_async):
    assert EnvConfig.get_choice_class("pusht_disturbed") is PushtDisturbedEnv
    cfg = PushtDisturbedEnv(obs_type="environment_state_agent_pos", num_kicks=1, kick_first_step=1, kick_last_step=1)
    envs = cfg.create_envs(n_envs=2, use_async_envs=use_async)
    vec = envs["pusht_disturbed"][0]
    try:
        obs, _ = vec.reset(seed=[0, 1])
        assert obs["environment_state"].shape == (2, 16)
        vec.step(np.array(obs["agent_pos"], dtype=np.float32))
        _, _, _, _, info = vec.step(np.array(obs["agent_pos"], dtype=np.float32))
        assert "kick" in info
    finally:
        vec.close()
