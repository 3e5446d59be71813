"""TDP where LeRobot drives robots: the per-tick rollout engine (``lerobot-rollout`` / ``lerobot-record``
build numpy observation frames from robot readings) and the async-inference policy server (chunks)."""

import pickle
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from lerobot.utils.feature_utils import build_dataset_frame, dataset_to_policy_features

from lerobot_tdp import TDPConfig, TDPPolicy, make_tdp_pre_post_processors

from .conftest import SMALL

# one xdist worker runs this file, so its module-scoped fixture is built once
pytestmark = pytest.mark.xdist_group("test_robot_inference")

# A two-joint arm with a front camera, in LeRobot dataset-feature form (what lerobot-record writes).
DATASET_FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (2,), "names": ["shoulder.pos", "elbow.pos"]},
    "observation.images.front": {"dtype": "image", "shape": (64, 64, 3), "names": ["height", "width", "channel"]},
    "action": {"dtype": "float32", "shape": (2,), "names": ["shoulder.pos", "elbow.pos"]},
}
STATS = {
    "observation.state": {"min": torch.tensor([-1.0, -1.0]), "max": torch.tensor([1.0, 1.0])},
    "observation.images.front": {"mean": torch.full((3, 1, 1), 0.5), "std": torch.full((3, 1, 1), 0.25)},
    "action": {"min": torch.tensor([-1.0, -1.0]), "max": torch.tensor([1.0, 1.0])},
}


def robot_reading(t: int) -> dict:
    """What robot.get_observation() returns: motor values by name and camera frames (H, W, C) uint8."""
    rng = np.random.default_rng(t)
    return {
        "shoulder.pos": 0.5 * np.sin(0.1 * t),
        "elbow.pos": 0.3 * np.cos(0.1 * t),
        "front": rng.integers(0, 255, (64, 64, 3), dtype=np.uint8),
    }


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    features = dataset_to_policy_features(DATASET_FEATURES)
    config = TDPConfig(
        input_features={k: v for k, v in features.items() if k != "action"},
        output_features={"action": features["action"]},
        crop_shape=(56, 56),
        spatial_softmax_num_keypoints=8,
        n_action_steps=4,
        **SMALL,
    )
    torch.manual_seed(0)
    policy = TDPPolicy(config)
    pre, post = make_tdp_pre_post_processors(config, STATS)
    path = tmp_path_factory.mktemp("robot_ckpt")
    policy.save_pretrained(path)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return path


def test_rollout_engine_acts_every_tick_from_robot_frames(checkpoint):
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot.rollout.inference.sync import SyncInferenceEngine

    policy = TDPPolicy.from_pretrained(checkpoint)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    engine = SyncInferenceEngine(
        policy,
        pre,
        post,
        DATASET_FEATURES,
        ["shoulder.pos", "elbow.pos"],
        task="reach",
        device="cpu",
        robot_type="two_joint_arm",
    )
    engine.reset()
    actions = []
    for t in range(10):
        frame = build_dataset_frame(DATASET_FEATURES, robot_reading(t), prefix="observation")
        actions.append(engine.get_action(frame))
    actions = torch.stack(actions)  # (T, 2)
    assert actions.shape == (10, 2) and torch.isfinite(actions).all()
    # Ticks 0 and 4 are DDIM samples (clipped to the normalised range): un-normalised, they lie in the
    # action range. Streamed ticks follow the field and need not.
    assert (actions[[0, 4]].abs() <= 1.0 + 1e-5).all()

    def rollout(readings):
        engine.reset()
        torch.manual_seed(0)
        return torch.stack(
            [engine.get_action(build_dataset_frame(DATASET_FEATURES, r, "observation")) for r in readings]
        )

    readings = [robot_reading(t) for t in range(4)]
    moved = readings[:2] + [{**r, "shoulder.pos": r["shoulder.pos"] + 0.8} for r in readings[2:]]
    same, pushed = rollout(readings), rollout(moved)
    # Reset restarts the schedule (same seed, same readings: same actions); a reading that changes mid-chunk
    # changes the very next streamed action, without waiting for the tick-4 boundary.
    torch.testing.assert_close(same, rollout(readings))
    torch.testing.assert_close(pushed[:2], same[:2])
    assert (pushed[2] - same[2]).abs().max() > 1e-4


def test_policy_server_serves_tdp_chunks(checkpoint, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # LeRobot's server logger writes ./logs/policy_server_<time>.log
    from lerobot.async_inference.configs import PolicyServerConfig
    from lerobot.async_inference.helpers import RemotePolicyConfig, TimedObservation
    from lerobot.async_inference.policy_server import PolicyServer

    from lerobot_tdp.async_inference import enable_tdp_in_policy_server

    enable_tdp_in_policy_server()
    server = PolicyServer(PolicyServerConfig(host="127.0.0.1", port=50111, fps=30))
    context = SimpleNamespace(peer=lambda: "test-client")
    server.Ready(None, context)
    specs = RemotePolicyConfig(
        policy_type="tdp",
        pretrained_name_or_path=str(checkpoint),
        lerobot_features=DATASET_FEATURES,
        actions_per_chunk=4,
        device="cpu",
    )
    server.SendPolicyInstructions(SimpleNamespace(data=pickle.dumps(specs)), context)
    assert isinstance(server.policy, TDPPolicy)
    chunks = []
    for i in range(3):  # a simulated client loop: one observation, one chunk back
        observation = TimedObservation(
            timestamp=float(i), timestep=4 * i, observation={**robot_reading(i), "task": "reach"}
        )
        chunk = server._predict_action_chunk(observation)
        assert [a.get_timestep() for a in chunk] == [4 * i + j for j in range(4)]
        chunks.append(torch.stack([a.get_action() for a in chunk]))
    chunks = torch.stack(chunks)  # (3, 4, 2)
    assert torch.isfinite(chunks).all() and (chunks[:, 0].abs() <= 1.0 + 1e-5).all()  # chunk starts: DDIM samples
    assert not torch.allclose(chunks[0], chunks[1]), "different observations must give different chunks"


def test_policy_driver_converts_push_t_frames_as_lerobot_eval_does(tmp_path):
    """PolicyDriver (DAgger collection, examples/trace_pusht.py) gets gym frames: its one camera is
    ``observation.image`` on image Push-T, HWC uint8, and must reach the policy as lerobot-eval's CHW in [0, 1]."""
    from lerobot.configs.types import FeatureType, PolicyFeature

    from lerobot_tdp.dagger import PolicyDriver

    config = TDPConfig(
        input_features={
            "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(2,)),
            "observation.image": PolicyFeature(type=FeatureType.VISUAL, shape=(3, 64, 64)),
        },
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(2,))},
        crop_shape=(56, 56),
        spatial_softmax_num_keypoints=8,
        n_action_steps=4,
        **SMALL,
    )
    stats = {
        "observation.state": STATS["observation.state"],
        "observation.image": STATS["observation.images.front"],
        "action": STATS["action"],
    }
    torch.manual_seed(0)
    policy = TDPPolicy(config)
    pre, post = make_tdp_pre_post_processors(config, stats)
    for thing in (policy, pre, post):
        thing.save_pretrained(tmp_path)
    rng = np.random.default_rng(0)
    frames = [
        {
            "observation.state": rng.uniform(-1, 1, 2).astype(np.float32),
            "observation.image": rng.integers(0, 255, (64, 64, 3), dtype=np.uint8),
        }
        for _ in range(3)
    ]
    driver = PolicyDriver(tmp_path)
    driver.reset(seed=7)
    driven = [driver(frame) for frame in frames]
    reference = TDPPolicy.from_pretrained(tmp_path).eval()
    torch.manual_seed(7)
    reference.reset()
    for frame, action in zip(frames, driven, strict=True):
        batch = {
            "observation.state": torch.from_numpy(frame["observation.state"])[None],
            "observation.image": torch.from_numpy(frame["observation.image"]).permute(2, 0, 1)[None].float() / 255,
        }
        with torch.inference_mode():
            expected = post(reference.select_action(pre(batch)))[0].numpy()
        assert action.shape == (2,) and action.dtype == np.float32
        np.testing.assert_allclose(action, expected, atol=1e-5)
