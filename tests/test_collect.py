"""The Push-T expert and lerobot-tdp-collect: success, dataset contents, replay, determinism, errors."""

import json

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDataset

from lerobot_tdp.collect import CollectConfig, collect, parse_args
from lerobot_tdp.envs.pusht import PushTTask, make_pusht_env, observation_to_frame
from lerobot_tdp.experts.pusht_expert import PushTPhysics, _env_state

# one xdist worker runs this file, so its module-scoped fixture is built once
pytestmark = pytest.mark.xdist_group("test_collect")


@pytest.mark.parametrize("seed", [3, 5, 7])
def test_expert_solves_fixed_seeds(seed):
    record = PushTTask().run_expert_episode("state", seed)
    assert record.success and record.length < 300


def test_physics_copy_predicts_the_env():
    env = make_pusht_env("state")
    env.reset(seed=0)
    u = env.unwrapped
    sim = PushTPhysics()
    agent_pos, agent_vel, block_pose = _env_state(u)
    sim.set_state(agent_pos, agent_vel, block_pose)
    block_xy = block_pose[:2]
    targets = [agent_pos + (block_xy - agent_pos) * min(1.0, 0.1 * i) for i in range(1, 15)]  # drive into the block
    for target in targets:
        env.step(np.asarray(target, dtype=np.float32))
        sim.step(np.asarray(target, dtype=np.float32))
    assert np.abs(_env_state(u)[2][:2] - block_xy).max() > 1.0  # the block was pushed
    np.testing.assert_allclose(sim.block_pose, _env_state(u)[2], atol=0.05)


def _collect(root, **kwargs):
    cfg = CollectConfig(task="pusht", obs_type="state", root=root, **{"num_episodes": 2, "seed": 0, **kwargs})
    return collect(cfg)


@pytest.fixture(scope="module")
def short_collection(tmp_path_factory):
    """110-step attempts: some seeds fail, so failures are recorded and skipped."""
    root = tmp_path_factory.mktemp("collect") / "pusht"
    _collect(root, num_episodes=2, seed=0, max_episode_steps=110, num_workers=2)
    return root


def test_failed_attempts_are_recorded_and_not_saved(short_collection):
    log = json.loads((short_collection / "meta/collection.json").read_text())
    episodes = log["episodes"]
    assert log["attempts"] == len(episodes) > 2
    assert [e["seed"] for e in episodes] == list(range(len(episodes)))
    assert sum(e["saved"] for e in episodes) == 2
    assert all(e["saved"] == e["success"] for e in episodes)
    assert any(not e["success"] for e in episodes)


def test_dataset_has_pusht_keys_lengths_and_task(short_collection):
    log = json.loads((short_collection / "meta/collection.json").read_text())
    ds = LeRobotDataset("local/pusht_state", root=short_collection)
    assert ds.fps == 10 and ds.meta.total_episodes == 2
    assert ds.features["observation.state"]["shape"] == (2,)
    assert ds.features["observation.environment_state"]["shape"] == (16,)
    assert ds.features["action"]["shape"] == (2,)
    saved_lengths = [e["length"] for e in log["episodes"] if e["saved"]]
    lengths = [int(ds.meta.episodes[i]["length"]) for i in range(2)]
    assert lengths == saved_lengths
    assert ds[0]["task"] == PushTTask.description


def test_replaying_actions_from_the_seed_reproduces_observations(short_collection):
    log = json.loads((short_collection / "meta/collection.json").read_text())
    seed = [e["seed"] for e in log["episodes"] if e["saved"]][0]
    ds = LeRobotDataset("local/pusht_state", root=short_collection)
    start, end = int(ds.meta.episodes[0]["dataset_from_index"]), int(ds.meta.episodes[0]["dataset_to_index"])
    env = make_pusht_env("state")
    obs, _ = env.reset(seed=seed)
    for i in range(start, end):
        frame = ds[i]
        recorded = observation_to_frame(obs)
        np.testing.assert_allclose(frame["observation.state"].numpy(), recorded["observation.state"], atol=1e-4)
        np.testing.assert_allclose(
            frame["observation.environment_state"].numpy(), recorded["observation.environment_state"], atol=1e-3
        )
        obs, _, terminated, _, info = env.step(frame["action"].numpy())
    assert terminated and info["is_success"]


def test_same_dataset_whatever_the_number_of_workers(short_collection, tmp_path):
    one = _collect(tmp_path / "one", num_episodes=2, seed=0, max_episode_steps=110, num_workers=1)
    a = LeRobotDataset("local/x", root=one)
    b = LeRobotDataset("local/x", root=short_collection)
    assert len(a) == len(b)
    for key in ("action", "observation.state", "observation.environment_state"):
        np.testing.assert_array_equal(np.stack(a.hf_dataset[key]), np.stack(b.hf_dataset[key]))
    assert (
        json.loads((one / "meta/collection.json").read_text())["episodes"]
        == json.loads((short_collection / "meta/collection.json").read_text())["episodes"]
    )


def test_keep_failed_saves_failures(tmp_path):
    root = _collect(tmp_path / "kept", num_episodes=1, seed=1, max_episode_steps=15, num_workers=1, keep_failed=True)
    log = json.loads((root / "meta/collection.json").read_text())
    assert log["episodes"] == [{"seed": 1, "success": False, "saved": True, "length": 15, "perturbed_ticks": 0}]


def test_existing_root_is_refused_unless_overwrite(short_collection, tmp_path):
    with pytest.raises(FileExistsError, match="already exists"):
        _collect(short_collection)
    root = tmp_path / "existing"
    root.mkdir()
    (root / "marker").write_text("x")
    _collect(root, num_episodes=1, seed=1, max_episode_steps=15, num_workers=1, keep_failed=True, overwrite=True)
    assert not (root / "marker").exists() and (root / "meta/info.json").exists()


def test_too_many_failures_leave_nothing_behind(tmp_path):
    root = tmp_path / "never"
    with pytest.raises(RuntimeError, match="Only 0 of 1 episodes succeeded"):
        _collect(root, num_episodes=1, seed=0, max_episode_steps=5, max_attempts=2, num_workers=1)
    assert not root.exists() and not (tmp_path / "never.partial").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--task=cartpole", "--root=/tmp/x"], "Unknown --task='cartpole'"),
        (["--task=pusht", "--obs_type=depth", "--root=/tmp/x"], "--obs_type='depth'"),
        (["--task=pusht", "--num_episodes=0", "--root=/tmp/x"], "--num_episodes must be >= 1"),
        (["--task=pusht", "--num_workers=0", "--root=/tmp/x"], "--num_workers must be >= 1"),
        (["--task=pusht"], "--root is required"),
        (["--task=pusht", "--root=/tmp/x", '--expert_options={"slip_gain": 0.1}'], "not options of the pusht expert"),
        (
            ["--task=tactile_grasp", "--root=/tmp/x", '--expert_options={"gain": 0.1}'],
            "not options of the tactile_grasp expert",
        ),
        (["--task=tactile_grasp", "--root=/tmp/x", '--expert_options={"slip_gain": 0}'], "slip_gain must be > 0"),
        (["--root=/tmp/x", "--record_after_success=-1"], "--record_after_success must be >= 0 ticks, got -1"),
        (["--task=pusht", "--root=/tmp/x", "--dagger_policy_path=/tmp"], "the pusht expert cannot label"),
        (["--task=tactile_grasp", "--root=/tmp/x", "--dagger_policy_path=/nonexistent"], "is not a checkpoint"),
        (["--task=tactile_grasp", "--root=/tmp/x", "--dagger_episodes=3"], "need --dagger_policy_path"),
        (["--task=tactile_grasp", "--root=/tmp/x", "--dagger_disturbance=true"], "need --dagger_policy_path"),
    ],
)
def test_bad_arguments_are_clear(args, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        parse_args(args)


def test_dagger_disturbance_runs_the_policys_episodes_only_under_the_disturbance(tmp_path, monkeypatch):
    """``--dagger_disturbance=true``: the driven attempts reach the task with ``disturbance=True``, the expert's
    own without it; meta/collection.json records the option."""
    import lerobot_tdp.collect as collect_module
    import lerobot_tdp.dagger as dagger
    from lerobot_tdp.envs.tactile_grasp import TactileGraspTask

    checkpoint = tmp_path / "ckpt"
    checkpoint.mkdir()
    (checkpoint / "config.json").write_text("{}")
    (checkpoint / "model.safetensors").write_bytes(b"weights")
    calls = []
    monkeypatch.setattr(dagger, "policy_driver", lambda path, overrides: ("driver", path, overrides))
    monkeypatch.setattr(
        TactileGraspTask, "run_expert_episode", lambda self, *args, **kwargs: calls.append(kwargs) or "record"
    )
    flags = ["--task=tactile_grasp", f"--root={tmp_path / 'data'}", f"--dagger_policy_path={checkpoint}"]
    cfg = parse_args([*flags, "--num_episodes=2", "--dagger_episodes=1", "--dagger_disturbance=true"])
    for driven in (False, True):
        collect_module._run_attempt(collect_module._attempt_args(cfg, 0, cfg.expert, driven))
    assert calls[0] == {}  # the expert's own episode: no driver, no disturbance
    assert calls[1] == {"driver": ("driver", str(checkpoint), ()), "disturbance": True}
    assert cfg.dagger["disturbance"] is True
    assert "disturbance" not in parse_args([*flags, "--num_episodes=2"]).dagger  # off: as recorded before it existed


class _ScriptedEnv:
    """An env whose success per tick is scripted: what record_expert_episode keeps past the first success."""

    def __init__(self, success_per_tick):
        self.success_per_tick, self.t = success_per_tick, 0

    def reset(self, seed):
        self.t = 0
        return {"t": 0}, {}

    def step(self, action):
        success = self.success_per_tick[self.t]
        self.t += 1
        return {"t": self.t}, 0.0, success, self.t == len(self.success_per_tick), {"is_success": success}

    def close(self):
        pass


@pytest.mark.parametrize(
    ("after", "expected_ticks"),
    [(0, [0, 1, 2]), (2, [0, 1, 2, 3, 4]), (5, [0, 1, 2, 3, 4])],  # success from tick 2, lost at tick 5
)
def test_recording_goes_on_past_success_only_while_it_lasts(after, expected_ticks):
    from lerobot_tdp.envs.tasks import record_expert_episode

    env = _ScriptedEnv([False, False, True, True, True, False, True, True])
    record = record_expert_episode(env, lambda: np.zeros(2), lambda obs: {"t": obs["t"]}, 0, 8, None, after)
    assert record.success and [f["t"] for f in record.frames] == expected_ticks


def test_a_failed_attempt_is_not_recorded_on():
    from lerobot_tdp.envs.tasks import record_expert_episode

    record = record_expert_episode(_ScriptedEnv([False] * 4), lambda: np.zeros(2), lambda o: o, 0, 4, None, 10)
    assert not record.success and record.length == 4


@pytest.fixture(scope="module")
def short_image_episode(tmp_path_factory):
    """One 6-tick image episode (kept although unfinished)."""
    root = tmp_path_factory.mktemp("collect_image") / "pusht_image"
    cfg = CollectConfig(
        task="pusht", obs_type="image", root=root, num_episodes=1, seed=4, max_episode_steps=6, keep_failed=True
    )
    collect(cfg)
    return root


@pytest.mark.parametrize("env_type", ["pusht", "pusht_disturbed"])
def test_lerobot_eval_env_shows_the_image_policy_the_frames_it_was_trained_on(short_image_episode, env_type):
    """LeRobot's eval env, made and read as lerobot-eval makes and reads it (96×96 frames declared), renders the
    recorded episode's frames pixel for pixel when replayed from its seed: what the camera encoder trains on is
    what it sees at evaluation (another render size, colour order or seeding would not pass)."""
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.envs.utils import preprocess_observation

    import lerobot_tdp.envs  # noqa: F401  (registers pusht_disturbed)

    root = short_image_episode
    ds = LeRobotDataset("local/pusht_image", root=root)
    seed = json.loads((root / "meta/collection.json").read_text())["episodes"][0]["seed"]
    cfg = make_env_config(env_type, obs_type="pixels_agent_pos", observation_height=96, observation_width=96)
    env = make_env(cfg, n_envs=1)[env_type][0]
    try:
        obs, _ = env.reset(seed=[seed])
        for i in range(len(ds)):
            seen = preprocess_observation(obs)
            recorded = ds[i]
            assert seen["observation.image"].shape == (1, *recorded["observation.image"].shape) == (1, 3, 96, 96)
            torch.testing.assert_close(seen["observation.image"][0], recorded["observation.image"], atol=0, rtol=0)
            torch.testing.assert_close(seen["observation.state"][0], recorded["observation.state"], atol=1e-4, rtol=0)
            obs, *_ = env.step(recorded["action"].numpy()[None])
        other, _ = env.reset(seed=[seed + 1])  # the frames tell seeds apart, so the equality above says something
        assert not torch.equal(preprocess_observation(other)["observation.image"][0], ds[0]["observation.image"])
    finally:
        env.close()
