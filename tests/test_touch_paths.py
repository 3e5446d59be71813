"""Touch on every path: recovery demonstrations, the normaliser on an untouched taxel through the real CLIs,
LeRobot's DP given touch, tactile through the robot and async-server inference paths, and bad tactile input."""

import json
import pickle
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.utils.feature_utils import build_dataset_frame, dataset_to_policy_features

from lerobot_tdp import TDPConfig, TDPPolicy, make_tdp_pre_post_processors
from lerobot_tdp.collect import collect, parse_args
from lerobot_tdp.envs.tasks import Perturbation, PerturbationBursts

from .conftest import SMALL

# one xdist worker runs this file, so its module-scoped fixture is built once
pytestmark = pytest.mark.xdist_group("test_touch_paths")


# ---- recovery demonstrations ----------------------------------------------------------------------------
def test_perturbation_bursts_change_the_executed_command_only_during_seeded_bursts():
    spec = Perturbation(scale=1.0, prob=0.2, ticks=(2, 4))
    shift = lambda rng, scale: lambda a: a + 10.0  # noqa: E731
    runs = []
    for _ in range(2):
        bursts = PerturbationBursts(spec, shift, seed=7)
        runs.append([bursts(np.zeros(2))[0] for _ in range(200)])
    assert runs[0] == runs[1]  # seeded
    executed = np.array(runs[0])
    assert set(executed) == {0.0, 10.0} and 0.1 < (executed > 0).mean() < 0.7
    lengths = np.diff(np.flatnonzero(np.diff(np.r_[0, executed > 0, 0])))[::2]  # burst lengths
    assert lengths.min() >= 2  # bursts may abut, so only the lower bound is exact
    with pytest.raises(ValueError, match="perturbation ticks"):
        Perturbation(scale=1.0, ticks=(0, 3))
    only_hand = PerturbationBursts(Perturbation(scale=1.0, prob=1.0, dims=(0, 1, 2)), shift, seed=0)
    np.testing.assert_array_equal(only_hand(np.zeros(4)), [10.0, 10.0, 10.0, 0.0])  # the squeeze is left alone


@pytest.mark.parametrize("task, obs_type", [("pusht", "state"), ("tactile_grasp", "state")])
def test_recovery_demonstrations_record_the_expert_label_not_the_executed_command(task, obs_type, tmp_path):
    root = collect(
        parse_args(
            [
                f"--task={task}",
                f"--obs_type={obs_type}",
                "--num_episodes=1",
                "--seed=3",
                f"--root={tmp_path / 'd'}",
                "--num_workers=1",
                "--perturb_scale=1.0",
                "--perturb_prob=0.2",
                "--keep_failed=true",
            ]
        )
    )
    log = json.loads((root / "meta" / "collection.json").read_text())
    assert log["perturbation"] == {"scale": 1.0, "prob": 0.2, "ticks": [3, 10], "dims": None}
    assert log["episodes"][0]["perturbed_ticks"] > 0
    ds = LeRobotDataset("local/p", root=root)
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    # Replaying the recorded labels does not reproduce the recorded observations: what ran was perturbed.
    from lerobot_tdp.envs.tasks import get_task

    env = get_task(task).make_env(obs_type) if task == "tactile_grasp" else None
    if env is None:
        from lerobot_tdp.envs.pusht import make_pusht_env

        env = make_pusht_env(obs_type)
    obs, _ = env.reset(seed=3)
    replayed = []
    for a in actions[:-1]:
        obs, *_ = env.step(a)
        replayed.append(obs["agent_pos"])
    recorded = np.stack([ds[i]["observation.state"].numpy() for i in range(1, ds.num_frames)])
    assert np.abs(np.stack(replayed) - recorded).max() > 1e-3


# ---- the normaliser through the real CLIs ---------------------------------------------------------------
@pytest.mark.e2e
def test_a_constant_tactile_feature_lit_at_run_time_stays_bounded_through_lerobot_train(tmp_path):
    from lerobot.policies.factory import make_pre_post_processors

    from .test_cli_e2e import TINY_POLICY, run_cli

    rng = np.random.default_rng(0)
    features = {
        "observation.state": {"dtype": "float32", "shape": (2,), "names": None},
        "observation.tactile": {"dtype": "float32", "shape": (64,), "names": None},
        "action": {"dtype": "float32", "shape": (2,), "names": None},
    }
    ds = LeRobotDataset.create("local/const", fps=10, features=features, root=tmp_path / "d", use_videos=False)
    for _ in range(3):
        for _ in range(20):
            x = rng.uniform(-1, 1, 2).astype(np.float32)
            ds.add_frame(
                {
                    "observation.state": x,
                    "observation.tactile": np.zeros(64, np.float32),
                    "action": x + 0.1,
                    "task": "t",
                }
            )
        ds.save_episode()
    ds.finalize()
    out = tmp_path / "train"
    run_cli(
        "lerobot-train",
        *TINY_POLICY,
        "--dataset.repo_id=local/const",
        f"--dataset.root={tmp_path / 'd'}",
        f"--output_dir={out}",
        "--steps=30",
        "--batch_size=8",
        "--num_workers=0",
        "--save_freq=30",
    )
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    policy = TDPPolicy.from_pretrained(ckpt)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    lit = torch.zeros(4, 64)
    lit[:, :8] = torch.tensor([0.05, 0.3, 1.0, 2.5, 0.05, 0.3, 1.0, 2.5])  # readings never seen in training
    batch = pre({"observation.state": torch.zeros(4, 2), "observation.tactile": lit})
    assert float(batch["observation.tactile"].abs().max()) < 10  # LeRobot's own min-max gives 2.5e8 here
    actions = torch.stack([post(policy.select_action(batch)) for _ in range(8)])
    assert torch.isfinite(actions).all() and float(actions.abs().max()) < 3.0  # actions in the data lie in ±1.1


# ---- tactile on the robot and async inference paths -----------------------------------------------------
TACTILE_DATASET_FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (2,), "names": ["shoulder.pos", "elbow.pos"]},
    "observation.tactile": {"dtype": "float32", "shape": (12,), "names": [f"taxel{i}" for i in range(12)]},
    "action": {"dtype": "float32", "shape": (2,), "names": ["shoulder.pos", "elbow.pos"]},
}
TACTILE_STATS = {
    "observation.state": {"min": torch.tensor([-1.0, -1.0]), "max": torch.tensor([1.0, 1.0])},
    "observation.tactile": {"min": torch.zeros(12), "max": torch.ones(12)},
    "action": {"min": torch.tensor([-1.0, -1.0]), "max": torch.tensor([1.0, 1.0])},
}


@pytest.fixture(scope="module")
def tactile_checkpoint(tmp_path_factory):
    features = dataset_to_policy_features(TACTILE_DATASET_FEATURES)
    config = TDPConfig(
        input_features={k: v for k, v in features.items() if k != "action"},
        output_features={"action": features["action"]},
        n_action_steps=4,
        **SMALL,
    )
    torch.manual_seed(0)
    policy = TDPPolicy(config)
    pre, post = make_tdp_pre_post_processors(config, TACTILE_STATS)
    path = tmp_path_factory.mktemp("tactile_ckpt")
    for thing in (policy, pre, post):
        thing.save_pretrained(path)
    return path


def reading(t: int, touch: float) -> dict:
    return {"shoulder.pos": 0.1 * t, "elbow.pos": -0.1 * t, **{f"taxel{i}": touch for i in range(12)}}


def test_rollout_engine_feeds_unbatched_robot_tactile_frames(tactile_checkpoint):
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot.rollout.inference.sync import SyncInferenceEngine

    runs = []
    for touch in (0.0, 0.9):
        torch.manual_seed(1)
        policy = TDPPolicy.from_pretrained(tactile_checkpoint)
        pre, post = make_pre_post_processors(policy.config, pretrained_path=str(tactile_checkpoint))
        engine = SyncInferenceEngine(
            policy,
            pre,
            post,
            TACTILE_DATASET_FEATURES,
            ["shoulder.pos", "elbow.pos"],
            task="t",
            device="cpu",
            robot_type="arm",
        )
        engine.reset()
        frames = [build_dataset_frame(TACTILE_DATASET_FEATURES, reading(t, touch), "observation") for t in range(4)]
        assert frames[0]["observation.tactile"].shape == (12,)  # one robot frame: no batch dimension
        runs.append(torch.stack([engine.get_action(f) for f in frames]))
    assert not torch.allclose(runs[0], runs[1])  # the touch reached the policy


def test_policy_server_forwards_tactile_to_the_policy(tactile_checkpoint, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # LeRobot's server logger writes ./logs/
    from lerobot.async_inference.configs import PolicyServerConfig
    from lerobot.async_inference.helpers import RemotePolicyConfig, TimedObservation
    from lerobot.async_inference.policy_server import PolicyServer

    from lerobot_tdp.async_inference import enable_tdp_in_policy_server

    enable_tdp_in_policy_server()
    server = PolicyServer(PolicyServerConfig(host="127.0.0.1", port=50112, fps=30))
    context = SimpleNamespace(peer=lambda: "test-client")
    server.Ready(None, context)
    specs = RemotePolicyConfig(
        policy_type="tdp",
        pretrained_name_or_path=str(tactile_checkpoint),
        lerobot_features=TACTILE_DATASET_FEATURES,
        actions_per_chunk=4,
        device="cpu",
    )
    server.SendPolicyInstructions(SimpleNamespace(data=pickle.dumps(specs)), context)
    seen = []
    original = server.policy.predict_action_chunk

    def spy(batch, **kwargs):
        seen.append(batch["observation.tactile"].clone())
        return original(batch, **kwargs)

    server.policy.predict_action_chunk = spy
    chunks = []
    for raw in (reading(0, 0.0), reading(0, 0.9)):
        torch.manual_seed(0)
        obs = TimedObservation(timestamp=0.0, timestep=0, observation={**raw, "task": "t"})
        chunks.append(torch.stack([a.get_action() for a in server._predict_action_chunk(obs)]))
    assert [float(s.mean()) for s in seen] == pytest.approx([-1.0, 0.8])  # normalised 0 and 0.9
    assert not torch.allclose(chunks[0], chunks[1])
    # an array under the dataset key works too (no per-taxel names needed)
    obs = TimedObservation(
        timestamp=1.0,
        timestep=4,
        observation={"shoulder.pos": 0.0, "elbow.pos": 0.0, "observation.tactile": np.full(12, 0.5), "task": "t"},
    )
    server._predict_action_chunk(obs)
    assert float(seen[-1].mean()) == pytest.approx(0.0)


# ---- bad tactile input --------------------------------------------------------------------------------
def _tactile_policy(**overrides):
    features = dataset_to_policy_features(TACTILE_DATASET_FEATURES)
    return TDPPolicy(
        TDPConfig(
            input_features={k: v for k, v in features.items() if k != "action"},
            output_features={"action": features["action"]},
            **{**SMALL, **overrides},
        )
    )


def test_tactile_of_the_wrong_length_is_named():
    policy = _tactile_policy()
    with pytest.raises(ValueError, match=r"'observation.tactile' has shape \(1, 10\), expected \(B, 12\)"):
        policy.select_action({"observation.state": torch.zeros(1, 2), "observation.tactile": torch.zeros(1, 10)})


def test_a_nan_taxel_is_named_not_zeroed():
    policy = _tactile_policy()
    tactile = torch.zeros(1, 12)
    tactile[0, 5] = float("nan")
    with pytest.raises(ValueError, match="'observation.tactile' contains 1 non-finite value"):
        policy.select_action({"observation.state": torch.zeros(1, 2), "observation.tactile": tactile})


def test_a_dataset_without_the_named_tactile_key_is_named():
    with pytest.raises(ValueError, match=r"`tactile_keys` \['observation.tactile_left'\] are not among the input"):
        _tactile_policy(tactile_keys=["observation.tactile_left"])
