"""What a TDP push to the Hub would upload (huggingface_hub intercepted: no network), and the card."""

import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest
from lerobot.configs.default import DatasetConfig
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets import LeRobotDatasetMetadata

from lerobot_tdp import TDPPolicy
from lerobot_tdp.hub import build_model_card

from .conftest import STATE_FEATURES, small_config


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
