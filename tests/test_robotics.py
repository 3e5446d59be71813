"""gymnasium-robotics tasks (the robotics extra, part of the test install): the mujoco compatibility fix, Fetch
pick-and-place (env type, disturbance, expert) and the Shadow-hand touch env type, through the real CLIs."""

import json

import numpy as np
import pytest

from lerobot_tdp.envs.fetch_pick_place import (
    CARRIED_LIFT,
    DISPLACEMENT_RANGE,
    FetchPickPlaceEnv,
    FetchPickPlaceTask,
    run_expert,
)


def test_the_compat_fix_makes_joint_utilities_see_joint_types_on_this_mujoco():
    import mujoco
    from gymnasium_robotics.utils import mujoco_utils

    from lerobot_tdp.envs.robotics_compat import enums_compare_with_numpy, patch_gymnasium_robotics

    patched = patch_gymnasium_robotics()
    assert patched == (not enums_compare_with_numpy())
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint name='free'/><geom size='0.1'/></body>"
        "<body><joint name='hinge' type='hinge'/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    pose = np.array([0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0])
    mujoco_utils.set_joint_qpos(model, data, "free", pose)  # raised an AssertionError on mujoco >= 3.12
    mujoco_utils.set_joint_qpos(model, data, "hinge", 0.5)
    np.testing.assert_allclose(mujoco_utils.get_joint_qpos(model, data, "free"), pose)
    np.testing.assert_allclose(mujoco_utils.get_joint_qpos(model, data, "hinge"), [0.5])
    assert mujoco_utils.get_joint_qvel(model, data, "free").shape == (6,)
    assert patch_gymnasium_robotics() == patched  # idempotent


def test_fetch_env_keys_shapes_and_determinism_per_seed():
    env = FetchPickPlaceEnv(render_mode=None)
    first, _ = env.reset(seed=7)
    assert first["agent_pos"].shape == (10,) and first["environment_state"].shape == (15,)
    actions = np.random.default_rng(0).uniform(-1, 1, (10, 4)).astype(np.float32)
    trace = [env.step(a)[0]["environment_state"] for a in actions]
    again, _ = env.reset(seed=7)
    np.testing.assert_array_equal(again["environment_state"], first["environment_state"])
    np.testing.assert_allclose([env.step(a)[0]["environment_state"] for a in actions], trace, atol=1e-6)
    other, _ = env.reset(seed=8)
    assert not np.allclose(other["environment_state"], first["environment_state"])
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(np.zeros(3))


def test_fetch_expert_succeeds_on_seeds_it_was_not_written_on():
    results = [run_expert(seed) for seed in range(20000, 20040)]
    successes = [ok for ok, _, _ in results]
    assert np.mean(successes) >= 0.95, f"expert success {np.mean(successes):.0%}"


def test_fetch_disturbance_knocks_the_carried_block_away_once_and_the_expert_recovers():
    displaced, recovered = 0, 0
    for seed in range(20100, 20120):
        ok, _, env = run_expert(seed, disturbance=True)
        assert len(env.displacements) <= 1
        if env.displacements:
            displaced += 1
            recovered += ok
            distance = np.linalg.norm(env.displacements[0]["displacement"])  # shorter only if kept on the table
            assert 0.0 < distance <= DISPLACEMENT_RANGE[1] + 1e-6
    assert displaced >= 12, f"only {displaced} of 20 episodes were disturbed"
    assert recovered >= 0.9 * displaced
    _, _, clean = run_expert(20100)  # the same seed undisturbed
    assert clean.displacements == []
    clean.reset(seed=20100)
    assert clean.block_height() < CARRIED_LIFT  # a resting block never triggers the knock


def test_fetch_task_records_finalised_demonstrations(tmp_path):
    from lerobot.datasets import LeRobotDataset

    from lerobot_tdp.collect import collect, parse_args

    root = collect(
        parse_args(["--task=fetch_pick_place", "--num_episodes=3", f"--root={tmp_path}/d", "--num_workers=1"])
    )
    ds = LeRobotDataset("local/fetch", root=root)
    assert ds.num_episodes == 3
    assert ds.features["observation.environment_state"]["shape"] == (15,)
    assert FetchPickPlaceTask().features("state")["action"]["shape"] == (4,)
    summary = json.loads((root / "meta" / "collection.json").read_text())
    assert all(e["success"] for e in summary["episodes"])


@pytest.mark.e2e
def test_tdp_trains_on_a_shadow_hand_recording_and_evaluates_on_the_env_type(tmp_path):
    from lerobot_tdp.collect import collect, parse_args
    from tests.test_cli_e2e import run_cli, train

    task = ["--task=shadow_hand_touch", "--num_episodes=2", "--max_episode_steps=12", "--keep_failed=true"]
    data = collect(parse_args([*task, f"--root={tmp_path / 'data'}", "--num_workers=1"]))
    out = tmp_path / "train"
    train(data, out, 2, repo_id="local/shadow_hand")
    checkpoint = out / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((checkpoint / "config.json").read_text())["input_features"]["observation.tactile"]["shape"] == [
        92
    ]
    run_cli(
        "lerobot-eval",
        f"--policy.path={checkpoint}",
        "--env.type=shadow_hand_touch",
        "--env.episode_length=8",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        "--policy.device=cpu",
        f"--output_dir={tmp_path / 'eval'}",
    )
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())["overall"]
    assert info["n_episodes"] == 2 and len(info["video_paths"]) >= 1


@pytest.mark.e2e
def test_fetch_benchmark_smoke_run(tmp_path):
    """examples/benchmark_fetch.py end to end: collect, lerobot-train (tdp, diffusion), lerobot-eval on
    --env.type=fetch_pick_place clean and disturbed, results in the Push-T schema."""
    from tests.test_benchmarks import run_benchmark_smoke

    results_path = tmp_path / "fetch_smoke.json"
    results = run_benchmark_smoke("benchmark_fetch.py", tmp_path / "work", results_path, "--policies=tdp,diffusion")
    assert list(results["policies"]) == ["tdp", "diffusion"]
    for entry in results["policies"].values():
        assert len(entry["disturbed"]["episodes"]["success"]) == 2
    assert "| tdp − diffusion | disturbed |" in results_path.with_suffix(".md").read_text()


def test_a_gymnasium_robotics_env_first_leaves_headless_rendering_working():
    """gymnasium-robotics imports mujoco; without MUJOCO_GL set first, no EGL renderer could be made afterwards in
    that process (the tactile cameras failed with 'gladLoadGL error')."""
    import os
    import subprocess
    import sys

    code = (
        "from lerobot_tdp.envs.fetch_pick_place import FetchPickPlaceEnv\n"
        "FetchPickPlaceEnv(render_mode=None).reset(seed=0)\n"
        "from lerobot_tdp.envs.tactile_grasp import TactileGraspEnv\n"
        "obs, _ = TactileGraspEnv(obs_type='pixels_agent_pos').reset(seed=0)\n"
        "assert obs['pixels']['top'].std() > 0\n"
        "print('rendered')"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0 and "rendered" in proc.stdout, proc.stderr[-3000:]
