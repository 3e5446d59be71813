"""The Hub round trip through the real CLIs, offline: ``lerobot-train --policy.repo_id=...`` pushes, and
``lerobot-eval --policy.path=<repo id>`` loads through LeRobot's standard download path. huggingface_hub's
network calls are replaced in the subprocesses by tests/fake_hub/sitecustomize.py (a local folder)."""

import json
import os
from pathlib import Path

import pytest

from .test_cli_e2e import BIN, TINY_POLICY

# one xdist worker runs this file, so its module-scoped fixture is built once
pytestmark = [pytest.mark.e2e, pytest.mark.xdist_group("test_hub_cli")]
FAKE_HUB = Path(__file__).parent / "fake_hub"
REPO_ID = "someone/tdp_tiny_pusht"


def run_with_fake_hub(hub_dir: Path, name: str, *args: str) -> str:
    import subprocess

    env = {
        **os.environ,
        "HF_HUB_OFFLINE": "1",
        "HF_DATASETS_OFFLINE": "1",
        "FAKE_HUB_DIR": str(hub_dir),
        "PYTHONPATH": os.pathsep.join(filter(None, [str(FAKE_HUB), os.environ.get("PYTHONPATH")])),
    }
    proc = subprocess.run([str(BIN / name), *args], capture_output=True, text=True, timeout=600, env=env, check=False)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{name} exited {proc.returncode}:\n{output[-4000:]}"
    return output


def calls(hub_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (hub_dir / "calls.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def pushed(tiny_state_dataset, tmp_path_factory):
    hub = tmp_path_factory.mktemp("hub")
    out = tmp_path_factory.mktemp("train") / "run"
    run_with_fake_hub(
        hub,
        "lerobot-train",
        *[a for a in TINY_POLICY if not a.startswith("--policy.push_to_hub")],
        f"--policy.repo_id={REPO_ID}",
        "--dataset.repo_id=local/tiny_pusht",
        f"--dataset.root={tiny_state_dataset}",
        f"--output_dir={out}",
        "--steps=2",
        "--batch_size=4",
        "--num_workers=0",
        "--save_freq=2",
    )
    return hub


def test_lerobot_train_pushes_weights_config_processors_and_a_tdp_card(pushed):
    repo = pushed / REPO_ID.replace("/", "__")
    uploaded = {p.relative_to(repo).as_posix() for p in repo.rglob("*") if p.is_file()}
    assert {
        "config.json",
        "model.safetensors",
        "train_config.json",
        "README.md",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
    } <= uploaded
    assert any(f.startswith("policy_preprocessor_step_") and f.endswith(".safetensors") for f in uploaded), uploaded
    assert {c["call"] for c in calls(pushed)} >= {"create_repo", "upload_folder"}
    card = (repo / "README.md").read_text()
    assert "Tube Diffusion Policy" in card and "arxiv.org/abs/2604.23609" in card
    for tag in ("lerobot", "tdp", "robotics"):
        assert f"- {tag}" in card
    assert "local/tiny_pusht" in card and f"--policy.path={REPO_ID}" in card
    config = json.loads((repo / "config.json").read_text())
    assert config["type"] == "tdp" and config["repo_id"] == REPO_ID


def test_lerobot_eval_loads_the_policy_by_repo_id(pushed, tmp_path):
    before = len(calls(pushed))
    run_with_fake_hub(
        pushed,
        "lerobot-eval",
        f"--policy.path={REPO_ID}",
        "--env.type=pusht",
        "--env.obs_type=environment_state_agent_pos",
        "--env.episode_length=10",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        "--policy.device=cpu",
        f"--output_dir={tmp_path / 'eval'}",
    )
    downloaded = {f for c in calls(pushed)[before:] if c["call"] == "hf_hub_download" for f in c["files"]}
    assert {"config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"} <= downloaded
    assert json.loads((tmp_path / "eval" / "eval_info.json").read_text())["overall"]["n_episodes"] == 1
