"""TDP's pre/post-processors: the statistics its normaliser gets (spread floor, per-channel tactile pooling,
signed log), their exact inverse, and vectors LeRobot's batch step does not know."""

import json

import numpy as np
import pytest
import torch
from lerobot.configs import NormalizationMode
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.processor import make_default_pre_post_processors

from lerobot_tdp import TDPConfig, make_tdp_pre_post_processors
from lerobot_tdp.configuration_tdp import TDPConfigError
from lerobot_tdp.processor_tdp import floor_spread, pool_per_channel, signed_exp, signed_log, tdp_normalization_stats

from .conftest import SMALL

LAYOUT = (2, 3, 4, 5)  # pads, channels, rows, cols
D = int(np.prod(LAYOUT))


def tactile_config(**overrides) -> TDPConfig:
    return TDPConfig(
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (3,)),
            "observation.tactile": PolicyFeature(FeatureType.STATE, (D,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))},
        **{**SMALL, **overrides},
    )


def stats_of(frames: dict[str, np.ndarray]) -> dict:
    return {
        k: {
            "min": v.min(0),
            "max": v.max(0),
            "mean": v.mean(0),
            "std": v.std(0),
            "q01": np.quantile(v, 0.01, axis=0),
            "q99": np.quantile(v, 0.99, axis=0),
        }
        for k, v in frames.items()
    }


def tactile_frames(n=500, seed=0) -> np.ndarray:
    """Contact patches in the middle of each pad; the border taxels never light (range 0), as on the task."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, *LAYOUT))
    x[:, :, 0, 1:3, 1:4] = rng.uniform(0, 2.0, (n, 2, 2, 3))  # depth (mm)
    x[:, :, 1:, 1:3, 1:4] = rng.uniform(0, 15.0, (n, 2, 2, 2, 3))  # slip (cm/s)
    return x.reshape(n, D).astype(np.float32)


def data():
    rng = np.random.default_rng(1)
    return {
        "observation.state": rng.uniform([-1, 0.03, 5], [1, 0.031, 5], (500, 3)).astype(np.float32),
        "observation.tactile": tactile_frames(),
        "action": np.stack([rng.uniform(-1, 1, 500), rng.uniform(-2, 8, 500)], 1).astype(np.float32),
    }


def test_spread_floor_keeps_ordinary_ranges_and_lower_ends():
    entry = {"min": np.array([0.0, 0.03, 5.0]), "max": np.array([1.0, 0.030001, 5.0])}
    floor_spread(entry, NormalizationMode.MIN_MAX, 0.05)
    np.testing.assert_allclose(entry["min"], [0.0, 0.03, 5.0])
    np.testing.assert_allclose(entry["max"], [1.0, 0.03 + 0.05 * 0.030001, 5.0 + 5.0])  # ordinary, tiny, constant
    zero = {"mean": np.array([0.0, 2.0]), "std": np.array([0.0, 1e-9])}
    floor_spread(zero, NormalizationMode.MEAN_STD, 0.05)
    np.testing.assert_allclose(zero["std"], [1.0, 0.1])


def test_per_channel_pooling_equals_statistics_over_the_channel():
    frames = tactile_frames()
    pooled = pool_per_channel(stats_of({"t": frames})["t"], LAYOUT)
    grid = frames.reshape(-1, *LAYOUT)
    for c in range(LAYOUT[1]):
        values = grid[:, :, c]
        channel = np.zeros(LAYOUT, bool)
        channel[:, c] = True
        channel = channel.reshape(-1)
        np.testing.assert_allclose(pooled["min"][channel], values.min())
        np.testing.assert_allclose(pooled["max"][channel], values.max())
        np.testing.assert_allclose(pooled["mean"][channel], values.mean(), rtol=1e-6)
        np.testing.assert_allclose(pooled["std"][channel], values.std(), rtol=1e-5)


def test_a_never_touched_taxel_lit_at_run_time_stays_bounded():
    config = tactile_config(tactile_layout=LAYOUT)
    raw = stats_of(data())
    pre, _ = make_tdp_pre_post_processors(config, raw)
    lerobot_pre, _ = make_default_pre_post_processors(config, raw)
    lit = torch.zeros(1, D)
    lit[0, 0] = 0.05  # a border taxel (range 0 in the data) reads 0.05 mm
    obs = {"observation.state": torch.zeros(1, 3), "observation.tactile": lit}
    assert float(lerobot_pre(dict(obs))["observation.tactile"].abs().max()) > 1e6  # LeRobot's eps = 1e-8
    ours = pre(dict(obs))["observation.tactile"]
    assert float(ours.abs().max()) <= 1.0  # -1 + 2·0.05/2.0: inside the depth channel's range
    # and without a layout the whole vector is one channel: still bounded
    pre_flat, _ = make_tdp_pre_post_processors(tactile_config(), raw)
    assert float(pre_flat(dict(obs))["observation.tactile"].abs().max()) <= 1.0


def test_signed_log_is_inverted_exactly_and_normalised_in_log_space():
    config = tactile_config(signed_log_features={"action": [1], "observation.state": [2]}, signed_log_scale=0.1)
    raw = stats_of(data())
    pre, post = make_tdp_pre_post_processors(config, raw)
    action = torch.tensor([[0.3, -2.0], [0.3, 0.25], [0.3, 8.0], [-0.9, 0.0]])
    normalised = pre(
        {"observation.state": torch.zeros(4, 3), "observation.tactile": torch.zeros(4, D), "action": action}
    )["action"]
    torch.testing.assert_close(post(normalised), action, atol=1e-5, rtol=1e-5)
    lo, hi = signed_log(np.array([raw["action"]["min"][1], raw["action"]["max"][1]], dtype=np.float64), 0.1)
    expected = 2 * (signed_log(torch.tensor(0.25), 0.1) - lo) / (hi - lo) - 1
    torch.testing.assert_close(normalised[1, 1], expected.float(), atol=1e-4, rtol=0)
    # relative errors: the same 10 % force error is the same normalised distance at 0.3 N and at 3 N
    steps = [signed_log(torch.tensor(f * 1.1), 0.1) - signed_log(torch.tensor(f), 0.1) for f in (3.0, 6.0)]
    assert abs(float(steps[0] - steps[1])) < 0.01
    np.testing.assert_allclose(
        signed_exp(signed_log(np.array([-3.0, 0.0, 0.01, 7.0]), 0.5), 0.5), [-3.0, 0.0, 0.01, 7.0]
    )


def test_signed_log_takes_a_scale_per_key_and_old_processor_configs_keep_one_scale():
    from lerobot.processor import TransitionKey

    from lerobot_tdp.processor_tdp import SignedLogProcessorStep

    features = {"action": [1], "observation.state": [0]}
    config = tactile_config(signed_log_features=features, signed_log_scale=0.1, signed_log_scales={"action": 0.01})
    raw = stats_of(data())
    pre, post = make_tdp_pre_post_processors(config, raw)
    action = torch.tensor([[0.3, -0.2], [0.3, 0.0], [0.3, 0.005], [-0.9, 0.25]])
    state = torch.tensor([[0.5, 0.03, 5.0], [-0.5, 0.03, 5.0], [0.0, 0.03, 5.0], [0.9, 0.03, 5.0]])
    out = pre({"observation.state": state, "observation.tactile": torch.zeros(4, D), "action": action})
    torch.testing.assert_close(post(out["action"]), action, atol=1e-6, rtol=1e-5)
    # the action's dimension at s = 0.01, the state's at s = 0.1: each normalised over its own log-space range
    for key, x, scale in (("action", action[:, 1], 0.01), ("observation.state", state[:, 0], 0.1)):
        dim = features[key][0]
        lo, hi = signed_log(np.array([raw[key]["min"][dim], raw[key]["max"][dim]], dtype=np.float64), scale)
        expected = 2 * (signed_log(x.double(), scale) - lo) / (hi - lo) - 1
        torch.testing.assert_close(out[key][:, dim], expected.float(), atol=1e-4, rtol=0)
    # a processor saved before `scales` existed has only `scale`: it maps every key at that scale, as it did
    old = SignedLogProcessorStep(**{"dims": {"action": [1]}, "scale": 0.1, "inverse": False})
    mapped = old({TransitionKey.ACTION: action})[TransitionKey.ACTION]
    torch.testing.assert_close(mapped[:, 1], signed_log(action[:, 1], 0.1))


def test_signed_log_refuses_mean_std_and_bad_dimensions():
    raw = stats_of(data())
    config = tactile_config(signed_log_features={"observation.state": [2]})
    config.normalization_mapping = {**config.normalization_mapping, "STATE": NormalizationMode.MEAN_STD}
    with pytest.raises(ValueError, match="MEAN_STD"):
        tdp_normalization_stats(config, raw)
    with pytest.raises(ValueError, match=r"signed_log_features\['action'\]` must list dimensions in \[0, 2\)"):
        tactile_config(signed_log_features={"action": [2]}).validate_features()
    with pytest.raises(ValueError, match="'observation.force', which is not a feature"):
        tactile_config(signed_log_features={"observation.force": [0]}).validate_features()


def test_tactile_signed_log_channels_map_those_channels_of_every_pad_and_leave_the_others_linear():
    config = tactile_config(tactile_layout=LAYOUT, tactile_signed_log_channels=[1, 2], tactile_signed_log_scale=0.5)
    config.validate_features()
    pads, channels, rows, cols = LAYOUT
    expected_dims = [
        (p * channels + c) * rows * cols + i for p in range(pads) for c in (1, 2) for i in range(rows * cols)
    ]
    assert config.signed_log_dims == {"observation.tactile": expected_dims}
    raw = stats_of({**data(), "observation.tactile": tactile_frames()})
    pre, post = make_tdp_pre_post_processors(config, raw)
    tactile = torch.as_tensor(tactile_frames(4, seed=3))
    out = pre({"observation.state": torch.zeros(4, 3), "observation.tactile": tactile, "action": torch.zeros(4, 2)})
    grid = out["observation.tactile"].reshape(4, *LAYOUT)
    # slip (pooled per channel, in log space): 2 (slog(x) − slog(min)) / (slog(max) − slog(min)) − 1
    slip_raw = tactile.reshape(4, *LAYOUT)[:, :, 1:].double()
    lo, hi = 0.0, float(signed_log(np.float64(raw["observation.tactile"]["max"].reshape(LAYOUT)[:, 1:].max()), 0.5))
    torch.testing.assert_close(
        grid[:, :, 1:], (2 * signed_log(slip_raw, 0.5) / (hi - lo) - 1).float(), atol=1e-4, rtol=0
    )
    # depth stays linear over its pooled range
    depth_raw = tactile.reshape(4, *LAYOUT)[:, :, 0].double()
    depth_hi = float(raw["observation.tactile"]["max"].reshape(LAYOUT)[:, 0].max())
    torch.testing.assert_close(grid[:, :, 0], (2 * depth_raw / depth_hi - 1).float(), atol=1e-4, rtol=0)
    # slow slip is resolved finer than linearly: 0.5 → 1 cm/s spans several times more of the normalised range
    slow = signed_log(torch.tensor([0.5, 1.0], dtype=torch.float64), 0.5)
    assert float(slow[1] - slow[0]) / hi > 3 * 0.5 / 15.0
    assert post(out["action"]).shape == (4, 2)  # the action is untouched by the tactile channels


def test_tactile_signed_log_channels_need_a_layout_and_valid_channels():
    with pytest.raises(ValueError, match="needs flat tactile vectors with a `tactile_layout`"):
        tactile_config(tactile_encoder="mlp", tactile_signed_log_channels=[1]).validate_features()
    with pytest.raises(ValueError, match=r"distinct channels in \[0, 3\) of the layout \(2, 3, 4, 5\), got \[3\]"):
        tactile_config(tactile_layout=LAYOUT, tactile_signed_log_channels=[3]).validate_features()
    with pytest.raises(ValueError, match="both `signed_log_features`"):
        tactile_config(
            tactile_layout=LAYOUT,
            tactile_signed_log_channels=[1],
            signed_log_features={"observation.tactile": [0]},
        ).validate_features()
    with pytest.raises(TDPConfigError, match="`tactile_signed_log_scale` must be > 0"):
        tactile_config(tactile_signed_log_scale=0.0)


def test_unbatched_tactile_vectors_get_the_batch_dimension():
    config = tactile_config(tactile_layout=LAYOUT)
    pre, _ = make_tdp_pre_post_processors(config, stats_of(data()))
    out = pre({"observation.state": torch.zeros(3), "observation.tactile": torch.zeros(D)})
    assert out["observation.state"].shape == (1, 3) and out["observation.tactile"].shape == (1, D)


def test_processors_save_and_load_with_their_steps(tmp_path):
    from lerobot.policies.factory import make_pre_post_processors

    config = tactile_config(tactile_layout=LAYOUT, signed_log_features={"action": [1]}, signed_log_scale=0.1)
    pre, post = make_tdp_pre_post_processors(config, stats_of(data()))
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    pre2, post2 = make_pre_post_processors(config, pretrained_path=str(tmp_path))
    obs = {"observation.state": torch.rand(2, 3), "observation.tactile": torch.rand(2, D), "action": torch.rand(2, 2)}
    a, b = pre(dict(obs)), pre2(dict(obs))
    for key in obs:
        torch.testing.assert_close(a[key], b[key])
    torch.testing.assert_close(post(a["action"]), post2(b["action"]))


def test_action_deadband_holds_small_commands_on_its_dims_only(tmp_path):
    from lerobot.policies.factory import make_pre_post_processors

    config = tactile_config(action_deadband_dims=[1], action_deadband=0.02)
    pre, post = make_tdp_pre_post_processors(config, stats_of(data()))
    action = torch.tensor([[0.005, 0.01], [0.005, -0.019], [0.3, 0.021], [-0.01, -0.5], [0.0, 0.025]])
    normalised = pre(
        {"observation.state": torch.zeros(5, 3), "observation.tactile": torch.zeros(5, D), "action": action}
    )["action"]
    executed = post(normalised)
    # dim 1 below 0.02 in magnitude → exactly 0; at or above it, and dim 0 everywhere, as unnormalised
    torch.testing.assert_close(executed[:, 1], torch.tensor([0.0, 0.0, 0.021, -0.5, 0.025]), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(executed[:, 0], action[:, 0], atol=1e-5, rtol=1e-5)
    assert executed[0, 1] == 0 and executed[1, 1] == 0
    # saved with the checkpoint's post-processor; LeRobot's overrides change it on load (json-configurable)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "policy_postprocessor.json").read_text())
    step = next(s for s in saved["steps"] if s["registry_name"] == "tdp_action_deadband_processor")
    assert step["config"] == {"dims": [1], "threshold": 0.02}
    _, wider = make_pre_post_processors(
        config,
        pretrained_path=str(tmp_path),
        postprocessor_overrides={"tdp_action_deadband_processor": {"dims": [1], "threshold": 0.03}},
    )
    assert float(wider(normalised)[2, 1]) == 0.0


def test_action_deadband_is_the_identity_by_default_and_checks_its_values():
    from lerobot.processor import TransitionKey

    from lerobot_tdp.processor_tdp import ActionDeadbandProcessorStep

    _, post = make_tdp_pre_post_processors(tactile_config(), stats_of(data()))
    assert any(isinstance(s, ActionDeadbandProcessorStep) for s in post.steps)
    action = torch.tensor([[1e-4, -1e-4]])
    assert torch.equal(ActionDeadbandProcessorStep()({TransitionKey.ACTION: action})[TransitionKey.ACTION], action)
    with pytest.raises(ValueError, match=r"`dims` \[2\] do not fit an action of shape \(1, 2\)"):
        ActionDeadbandProcessorStep(dims=[2], threshold=0.1)({TransitionKey.ACTION: action})
    with pytest.raises(ValueError, match="`threshold` must be finite and >= 0, got -0.1"):
        ActionDeadbandProcessorStep(dims=[0], threshold=-0.1)
    with pytest.raises(ValueError, match=r"`action_deadband_dims` must list dimensions in \[0, 2\)"):
        tactile_config(action_deadband_dims=[2], action_deadband=0.1).validate_features()
    with pytest.raises(TDPConfigError, match="names no action dimension"):
        tactile_config(action_deadband=0.1)
    with pytest.raises(TDPConfigError, match="`action_deadband` must be a finite value >= 0, got nan"):
        tactile_config(action_deadband_dims=[0], action_deadband=float("nan"))
