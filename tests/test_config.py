import pytest
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_tdp import TDPConfig, TDPPolicy
from lerobot_tdp.configuration_tdp import TDPConfigError

from .conftest import STATE_FEATURES, TACTILE_FEATURES, small_config


def test_defaults_follow_the_paper():
    cfg = TDPConfig(device="cpu")
    assert (cfg.n_obs_steps, cfg.horizon, cfg.n_action_steps) == (2, 16, 8)
    assert cfg.observation_delta_indices == [-1, 0]
    assert TDPConfig(device="cpu", n_obs_steps=1).observation_delta_indices == [0]
    assert (cfg.num_train_timesteps, cfg.beta_schedule, cfg.prediction_type) == (100, "squaredcos_cap_v2", "epsilon")
    assert cfg.clip_sample and cfg.num_inference_steps == 2
    assert cfg.type == "tdp"
    assert cfg.get_optimizer_preset().lr == 1e-4
    assert cfg.get_scheduler_preset().name == "cosine"


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"n_action_steps": 17}, "n_action_steps"),
        ({"num_inference_steps": 101}, "num_inference_steps"),
        ({"num_inference_steps": 0}, "num_inference_steps"),
        ({"k": 0.0}, "`k` must be > 0"),
        ({"k": -1.0}, "`k` must be > 0"),
        ({"sigma0": 0.0}, "`sigma0` must be > 0"),
        ({"k": 31.0}, "`k` must be < 2"),
        ({"horizon": 1}, "horizon"),
        ({"inference_mode": "fast"}, "inference_mode"),
        ({"prediction_type": "v"}, "prediction_type"),
        ({"down_dims": (30, 64)}, "down_dims"),
        ({"stream_substeps": 0}, "stream_substeps"),
        ({"pretrained_backbone_weights": "ResNet18_Weights.IMAGENET1K_V1"}, "use_group_norm"),
        ({"boundary_init": "previous"}, "boundary_init"),
        ({"warm_start_strength": 0.0}, "warm_start_strength"),
        ({"boundary_candidates": 0}, "boundary_candidates"),
        ({"candidate_selection": "random"}, "candidate_selection"),
        ({"candidate_score_timesteps": []}, "candidate_score_timesteps"),
        ({"candidate_score_timesteps": [10, 100]}, r"candidate_score_timesteps.*\[0, num_train_timesteps=100\)"),
        ({"compile_mode": "fastest"}, "compile_mode"),
        ({"noise_scheduler_type": "DPM"}, "noise_scheduler_type"),
        ({"ddim_eta": 1.5}, r"`ddim_eta` must be in \[0, 1\]"),
        ({"one_step_loss_weight": -1.0}, "one_step_loss_weight"),
        ({"one_step_teacher_steps": 0}, "one_step_teacher_steps"),
        ({"tactile_encoder": "transformer"}, "tactile_encoder"),
        ({"tactile_layout": (2, 3, 4)}, "tactile_layout"),
        ({"tactile_layout": (2, 0, 4, 4)}, "tactile_layout"),
        ({"tactile_pca_components": 0}, "tactile_pca_components"),
        ({"normalization_range_floor": 1.0}, r"`normalization_range_floor` must be in \[0, 1\)"),
        ({"signed_log_scale": 0.0}, "`signed_log_scale` must be > 0"),
        ({"signed_log_scales": {"action": 0.01}}, "`signed_log_scales` names 'action', which `signed_log_features`"),
        (
            {"signed_log_features": {"action": [0]}, "signed_log_scales": {"action": -1.0}},
            r"`signed_log_scales\['action'\]` must be > 0",
        ),
        ({"ema_max_decay": 1.0}, "ema_max_decay"),
        ({"crop_shape": (84,)}, "crop_shape"),
        ({"n_image_obs_steps": 0}, "`n_image_obs_steps` must be an integer >= 1"),
        ({"n_image_obs_steps": 3}, r"`n_image_obs_steps` must be in \[1, n_obs_steps=2\]"),
    ],
)
def test_invalid_values_name_the_field(overrides, message):
    with pytest.raises(TDPConfigError, match=message):
        TDPConfig(device="cpu", **overrides)


def test_config_errors_are_not_value_errors_so_draccus_shows_them():
    """draccus turns a ValueError raised while building a config into "Couldn't instantiate class …"."""
    assert not issubclass(TDPConfigError, (ValueError, TypeError))


def test_no_observation_features_is_rejected():
    cfg = TDPConfig(
        device="cpu", input_features={}, output_features={"action": PolicyFeature(FeatureType.ACTION, (2,))}
    )
    with pytest.raises(ValueError, match="at least one observation feature"):
        cfg.validate_features()


def test_image_key_of_wrong_rank_is_rejected():
    cfg = small_config({"observation.image": PolicyFeature(FeatureType.VISUAL, (96, 96))})
    with pytest.raises(ValueError, match=r"'observation.image' must have shape \(C, H, W\)"):
        TDPPolicy(cfg)


def test_crop_larger_than_camera_is_rejected():
    cfg = small_config({"observation.image": PolicyFeature(FeatureType.VISUAL, (3, 24, 24))}, crop_shape=(28, 28))
    with pytest.raises(ValueError, match="crop_shape"):
        cfg.validate_features()


def test_unknown_tactile_key_is_rejected():
    cfg = small_config(STATE_FEATURES, tactile_keys=["observation.tactile"])
    with pytest.raises(ValueError, match="tactile_keys"):
        cfg.validate_features()


def test_feature_groups():
    cfg = small_config(TACTILE_FEATURES)
    assert set(cfg.tactile_features) == {"observation.tactile", "observation.tactile_image"}
    assert set(cfg.camera_features) == {"observation.images.top"}
    assert set(cfg.vector_features) == {"observation.state"}
    assert cfg.action_delta_indices == [-1, 0]
    assert cfg.observation_delta_indices == [-1, 0]


def test_the_chunk_loss_loads_the_next_horizon_actions_and_refuses_a_negative_weight():
    assert small_config(horizon=6, n_action_steps=4, chunk_prediction_loss_weight=0.5).action_delta_indices == [
        -1,
        0,
        1,
        2,
        3,
        4,
        5,
    ]
    with pytest.raises(TDPConfigError, match="chunk_prediction_loss_weight"):
        small_config(chunk_prediction_loss_weight=-1.0)
    further = small_config(horizon=6, n_action_steps=4, chunk_prediction_loss_weight=0.5, chunk_prediction_horizon=9)
    assert further.chunk_horizon == 9 and further.action_delta_indices == list(range(-1, 9))
    assert small_config(horizon=6, n_action_steps=4, chunk_prediction_horizon=9).action_delta_indices == [-1, 0]
    with pytest.raises(TDPConfigError, match=r"`chunk_prediction_horizon` must be >= 1 or None .*got 0"):
        small_config(chunk_prediction_loss_weight=0.5, chunk_prediction_horizon=0)


def test_drop_input_features_removes_keys_and_names_a_typo():
    features = {**STATE_FEATURES, "observation.tactile": PolicyFeature(FeatureType.STATE, (12,))}
    policy = TDPPolicy(
        small_config(features, drop_input_features=["observation.tactile"]),
        dataset_meta=type("Meta", (), {"features": {k: {} for k in [*features, "action"]}})(),
    )
    assert "observation.tactile" not in policy.config.input_features
    assert policy.config.tactile_features == {}
    with pytest.raises(ValueError, match="observation.tactil'"):
        TDPPolicy(
            small_config(features, drop_input_features=["observation.tactil"]),
            dataset_meta=type("Meta", (), {"features": {k: {} for k in features}})(),
        )
    # A saved config has already lost the key: loading it (no dataset) is not an error.
    TDPPolicy(small_config(STATE_FEATURES, drop_input_features=["observation.tactile"]))
