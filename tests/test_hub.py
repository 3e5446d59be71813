"""What a TDP push to the Hub would upload (huggingface_hub intercepted: no network), and the card."""

import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest
from lerobot.configs.default import DatasetConfig
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets import LeRobotDatasetMetadata

import lerobot_tdp
from lerobot_tdp import TDPConfig, TDPPolicy
from lerobot_tdp.hub import TDP_CARD_FIELDS, build_model_card

from .conftest import IMAGE_FEATURES, STATE_FEATURES, small_config


class FakeHfApi:
    """Records create_repo / upload_folder and keeps a copy of the uploaded folder."""

    uploads: list[dict] = []

    def create_repo(self, repo_id, private=None, exist_ok=False, **kwargs):
        return SimpleNamespace(repo_id=repo_id)

    def upload_folder(self, repo_id, folder_path, allow_patterns=None, **kwargs):
        copy = Path(self.capture_dir) / repo_id.replace("/", "__")
        shutil.copytree(folder_path, copy, dirs_exist_ok=True)
        FakeHfApi.uploads.append(
            {
                "repo_id": repo_id,
                "files": sorted(p.name for p in copy.iterdir()),
                "allow_patterns": allow_patterns,
                "dir": copy,
            }
        )
        return SimpleNamespace(repo_url=SimpleNamespace(url=f"https://huggingface.co/{repo_id}"))


@pytest.fixture
def fake_hub(monkeypatch, tmp_path):
    FakeHfApi.uploads = []
    FakeHfApi.capture_dir = tmp_path / "uploaded"
    monkeypatch.setattr("lerobot.policies.pretrained.HfApi", FakeHfApi)
    return FakeHfApi


def test_push_uploads_weights_config_train_config_and_a_tdp_card(fake_hub, tiny_state_dataset, tmp_path):
    config = small_config(STATE_FEATURES, repo_id="someone/tdp_pusht", tags=["pusht"])
    policy = TDPPolicy(config)
    cfg = TrainPipelineConfig(
        dataset=DatasetConfig(repo_id="local/tiny_pusht", root=str(tiny_state_dataset)),
        policy=config,
        steps=123,
        batch_size=4,
        output_dir=tmp_path / "run",
    )
    meta = LeRobotDatasetMetadata("local/tiny_pusht", root=tiny_state_dataset)
    policy.push_model_to_hub(cfg, dataset_meta=meta)

    (upload,) = fake_hub.uploads
    assert upload["repo_id"] == "someone/tdp_pusht"
    assert {"config.json", "model.safetensors", "train_config.json", "README.md"} <= set(upload["files"])
    card = (upload["dir"] / "README.md").read_text()
    assert "Tube Diffusion Policy" in card and "arxiv.org/abs/2604.23609" in card
    for tag in ("lerobot", "tdp", "robotics", "pusht"):
        assert f"- {tag}" in card
    assert "local/tiny_pusht" in card and "3 episodes, 60 frames, 10 FPS" in card
    assert "| Steps | 123 |" in card and "| Batch size | 4 |" in card
    assert "| Tube gain k / width σ0 / stream-loss weight | 5.0 / 0.1 / 1.0 |" in card
    assert "`observation.environment_state` | ENV | `(16,)`" in card
    assert "lerobot-eval --policy.path=someone/tdp_pusht" in card
    assert "No evaluation results were attached" in card


def test_card_shows_eval_results_when_known():
    config = small_config(STATE_FEATURES)
    overall = {"n_episodes": 50, "pc_success": 62.0, "avg_max_reward": 0.8512, "avg_sum_reward": 71.25}
    card = str(build_model_card(config, "local/pusht", eval_results=overall))
    assert "| 50 | 62.0 | 0.851 | 71.25 |" in card
    assert "<hf_user>/<policy_repo_id>" in card  # no repo id yet: a placeholder, not a wrong name
    assert "Action deadband" not in card


def test_every_setting_the_card_template_reads_is_given_to_it():
    # jinja renders an unknown name as empty (falsy), so a setting missing from TDP_CARD_FIELDS would be shown wrong
    template = (Path(lerobot_tdp.__file__).parent / "templates" / "tdp_modelcard.md").read_text(encoding="utf-8")
    read = set(re.findall(r"\btdp\.([a-z_0-9]+)", template))
    assert read, "the template reads no tdp.* setting: the pattern no longer matches it"
    assert read <= set(TDP_CARD_FIELDS), f"the card reads {sorted(read - set(TDP_CARD_FIELDS))}, not in TDP_CARD_FIELDS"


def test_card_names_an_action_deadband_when_set():
    config = small_config(STATE_FEATURES, action_deadband_dims=[1], action_deadband=0.02)
    card = str(build_model_card(config, "local/pusht"))
    assert "| Action deadband (executed as 0 below) | dims [1]: 0.02 |" in card
    assert "Tactile channels in signed log" not in card


def test_card_names_the_image_steps_when_fewer_than_the_history():
    assert "Observation steps whose images" not in str(build_model_card(small_config(IMAGE_FEATURES), "local/pusht"))
    config = small_config(IMAGE_FEATURES, n_image_obs_steps=1)
    card = str(build_model_card(config, "local/pusht"))
    rows = "| Observation history / horizon / executed per chunk | 2 / 16 / 8 |\n| Observation steps whose images"
    assert rows in card


def test_card_says_when_the_stream_loss_is_kept_off_the_encoders():
    default_card = str(build_model_card(small_config(STATE_FEATURES), "local/pusht"))
    config = small_config(STATE_FEATURES, stream_loss_trains_encoder=False, stream_loss_weight=0.5)
    card = str(build_model_card(config, "local/pusht"))
    assert "/ 0.5 (U-Net only: the observation encoders learn from the diffusion loss alone) |" in card
    assert "U-Net only" not in default_card


def test_card_names_the_auxiliary_chunk_loss_when_trained_with_it():
    default_card = str(build_model_card(small_config(STATE_FEATURES), "local/pusht"))
    card = str(build_model_card(small_config(STATE_FEATURES, chunk_prediction_loss_weight=0.5), "local/pusht"))
    assert "| weight 0.5, the next 16 actions |" in card
    assert "Auxiliary chunk loss" not in default_card
    further = small_config(STATE_FEATURES, chunk_prediction_loss_weight=0.5, chunk_prediction_horizon=32)
    assert "| weight 0.5, the next 32 actions |" in str(build_model_card(further, "local/pusht"))


def test_card_names_tactile_channels_in_signed_log_when_set():
    config = small_config(STATE_FEATURES, tactile_signed_log_channels=[1, 2], tactile_signed_log_scale=0.5)
    card = str(build_model_card(config, "local/tactile_grasp"))
    assert "| Tactile channels in signed log (scale 0.5) | [1, 2] |" in card


def test_push_holds_the_acting_ema_weights_only_and_loads_back_acting_the_same(fake_hub, tiny_state_dataset, tmp_path):
    import torch
    from safetensors.torch import load_file

    config = small_config(STATE_FEATURES, repo_id="someone/tdp_pusht")
    torch.manual_seed(0)
    policy = TDPPolicy(config)
    with torch.no_grad():  # make the EMA differ from the trained weights, as after training
        for p in policy.model.parameters():
            p.add_(0.1 * torch.randn_like(p))
    cfg = TrainPipelineConfig(
        dataset=DatasetConfig(repo_id="local/tiny_pusht", root=str(tiny_state_dataset)),
        policy=config,
        output_dir=tmp_path / "run",
    )
    policy.save_pretrained(tmp_path / "training_checkpoint")
    policy.push_model_to_hub(cfg)
    (upload,) = fake_hub.uploads
    pushed = load_file(upload["dir"] / "model.safetensors")
    full = load_file(tmp_path / "training_checkpoint" / "model.safetensors")
    assert set(pushed) == {k for k in full if k.startswith("model.")}  # half the tensors: no ema.* copy
    for key, value in pushed.items():
        torch.testing.assert_close(value, full["ema.module." + key[len("model.") :]])  # ...and they are the EMA's
    size = (upload["dir"] / "model.safetensors").stat().st_size
    assert size < 0.55 * (tmp_path / "training_checkpoint" / "model.safetensors").stat().st_size
    assert policy.config.use_ema  # the live policy is untouched by the push
    card = (upload["dir"] / "README.md").read_text()
    assert "the EMA of the trained weights, stored as the model's own" in card

    loaded = TDPPolicy.from_pretrained(upload["dir"])
    assert loaded.config.use_ema is False and loaded.ema is None
    policy.eval()
    noise = torch.randn(2, 2, generator=torch.Generator().manual_seed(0))
    obs = {"observation.state": torch.rand(2, 2), "observation.environment_state": torch.rand(2, 16)}
    for tick in range(4):
        kwargs = {"noise": noise} if tick == 0 else {}
        torch.testing.assert_close(loaded.select_action(obs, **kwargs), policy.select_action(obs, **kwargs))


def test_a_training_checkpoint_loaded_without_ema_acts_with_its_trained_weights(tmp_path, caplog):
    import torch

    torch.manual_seed(0)
    policy = TDPPolicy(small_config(STATE_FEATURES))
    with torch.no_grad():  # make the trained weights differ from the EMA copy, as after training
        for p in policy.model.parameters():
            p.add_(0.1 * torch.randn_like(p))
    policy.save_pretrained(tmp_path)
    config = TDPConfig.from_pretrained(tmp_path)
    config.use_ema = False  # what `--policy.use_ema=false` sets
    with caplog.at_level("WARNING"):
        trained = TDPPolicy.from_pretrained(tmp_path, config=config)
    assert trained.ema is None
    assert "acts with the trained weights and leaves the EMA copy out" in caplog.text
    for key, value in policy.model.state_dict().items():
        torch.testing.assert_close(trained.model.state_dict()[key], value)
    averaged = TDPPolicy.from_pretrained(tmp_path)
    for key, value in policy.ema.module.state_dict().items():
        torch.testing.assert_close(averaged.inference_model.state_dict()[key], value)
    assert any(
        not torch.equal(trained.model.state_dict()[k], averaged.inference_model.state_dict()[k])
        for k in trained.model.state_dict()
    )


def test_loading_refuses_missing_or_unexpected_weights(tmp_path):
    import torch
    from safetensors.torch import load_file, save_file

    policy = TDPPolicy(small_config(STATE_FEATURES))
    policy.save_pretrained(tmp_path)
    weights = load_file(tmp_path / "model.safetensors")
    save_file({k: v for k, v in weights.items() if not k.startswith("ema.")}, tmp_path / "model.safetensors")
    with pytest.raises(ValueError, match=r"missing key\(s\) \['ema\.module.*holds no EMA weights.*use_ema=false"):
        TDPPolicy.from_pretrained(tmp_path)
    save_file({**weights, "model.extra.weight": torch.zeros(1)}, tmp_path / "model.safetensors")
    with pytest.raises(ValueError, match=r"1 unexpected key\(s\) \['model\.extra\.weight'\]"):
        TDPPolicy.from_pretrained(tmp_path)
