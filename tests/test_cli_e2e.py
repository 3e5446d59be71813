"""lerobot-train / lerobot-eval run as subprocesses on tiny generated datasets, with the plugin discovered."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

pytestmark = pytest.mark.e2e

BIN = Path(sys.executable).parent
TINY_POLICY = [
    "--policy.type=tdp",
    "--policy.down_dims=[32,64]",
    "--policy.diffusion_step_embed_dim=16",
    "--policy.tau_embed_dim=16",
    "--policy.spatial_softmax_num_keypoints=8",
    "--policy.scheduler_warmup_steps=2",
    "--policy.device=cpu",
    "--policy.push_to_hub=false",
]
CHECKPOINT_FILES = {
    "config.json",
    "model.safetensors",
    "train_config.json",
    "policy_preprocessor.json",
    "policy_postprocessor.json",
}


def run_cli(name: str, *args: str, timeout=600) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "MUJOCO_GL": "egl"}
    proc = subprocess.run([str(BIN / name), *args], capture_output=True, text=True, timeout=timeout, env=env)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{name} exited {proc.returncode}:\n{output[-4000:]}"
    return output


def train(dataset_root, output_dir, steps, *extra, repo_id="local/tiny_pusht"):
    return run_cli(
        "lerobot-train",
        *TINY_POLICY,
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={dataset_root}",
        f"--output_dir={output_dir}",
        f"--steps={steps}",
        "--batch_size=4",
        "--num_workers=0",
        "--log_freq=1",
        f"--save_freq={steps}",
        *extra,
    )


def evaluate(checkpoint, output_dir, obs_type, env_type="pusht", *extra):
    run_cli(
        "lerobot-eval",
        f"--policy.path={checkpoint}",
        f"--env.type={env_type}",
        f"--env.obs_type={obs_type}",
        "--env.episode_length=20",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        "--policy.device=cpu",
        f"--output_dir={output_dir}",
        *extra,
    )
    return json.loads((Path(output_dir) / "eval_info.json").read_text())


def _checkpoint(output_dir, step):
    return Path(output_dir) / "checkpoints" / f"{step:06d}" / "pretrained_model"


@pytest.mark.parametrize("variant", ["state", "image"])
def test_train_then_eval_through_the_clis(variant, tiny_state_dataset, tiny_image_dataset, tmp_path):
    root = tiny_state_dataset if variant == "state" else tiny_image_dataset
    log = train(root, tmp_path / "train", 3)
    assert "loss_diffusion:" in log and "loss_stream:" in log
    checkpoint = _checkpoint(tmp_path / "train", 3)
    files = {p.name for p in checkpoint.iterdir()}
    assert files >= CHECKPOINT_FILES
    assert any(f.startswith("policy_preprocessor_") and f.endswith(".safetensors") for f in files)  # stats
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["type"] == "tdp"
    expected_keys = (
        {"observation.state", "observation.environment_state"}
        if variant == "state"
        else {"observation.state", "observation.image"}
    )
    assert set(config["input_features"]) == expected_keys
    obs_type = "environment_state_agent_pos" if variant == "state" else "pixels_agent_pos"
    info = evaluate(checkpoint, tmp_path / "eval", obs_type)
    overall = info["overall"]
    assert overall["n_episodes"] == 1 and 0.0 <= overall["pc_success"] <= 100.0
    assert overall["video_paths"] and Path(overall["video_paths"][0]).exists()


def test_eval_on_the_disturbed_env_type_batched_with_async_envs(tiny_state_dataset, tmp_path):
    train(tiny_state_dataset, tmp_path / "train", 2)
    info = evaluate(
        _checkpoint(tmp_path / "train", 2),
        tmp_path / "eval",
        "environment_state_agent_pos",
        "pusht_disturbed",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        "--eval.use_async_envs=true",
        "--env.kick_first_step=2",
        "--env.kick_last_step=10",
    )
    assert info["overall"]["n_episodes"] == 2


def test_resume_continues_from_the_last_checkpoint(tiny_state_dataset, tmp_path):
    """An uninterrupted 8-step run vs. the same run resumed from its step-4 checkpoint.

    What resume restores exactly: weights, EMA weights and their step count, optimizer, LR schedule and data
    order ("Resuming data order at epoch 0, sample 16"). Where LeRobot 0.6.1 differs: it restores the global
    RNG and only then builds a new DataLoader iterator, whose base seed is one draw from that RNG; the
    uninterrupted run made that draw at step 0. TDP's training noise (diffusion ε, k, τ, tube samples) comes
    from the global torch RNG, so after resume it is a shifted stream and the weights are close to, not equal
    to, the uninterrupted run's. The test pins both facts.
    """
    extra = ["--seed=7"]
    full = tmp_path / "full"
    train(tiny_state_dataset, full, 8, "--save_freq=4", *extra)
    resumed = tmp_path / "resumed"
    (resumed / "checkpoints").mkdir(parents=True)
    shutil.copytree(full / "checkpoints" / "000004", resumed / "checkpoints" / "000004")
    (resumed / "checkpoints" / "last").symlink_to("000004")
    log = run_cli(
        "lerobot-train",
        f"--config_path={_checkpoint(resumed, 4) / 'train_config.json'}",
        "--resume=true",
        f"--output_dir={resumed}",
    )
    assert "Resuming data order at epoch 0, sample 16" in log
    start = load_file(_checkpoint(full, 4) / "model.safetensors")
    a = load_file(_checkpoint(full, 8) / "model.safetensors")
    b = load_file(_checkpoint(resumed, 8) / "model.safetensors")
    assert int(a["ema.n_averaged"]) == int(b["ema.n_averaged"]) == 8
    moved = torch.cat([(a[k] - start[k]).flatten() for k in a if k.startswith("model.")]).norm()
    gap = torch.cat([(a[k] - b[k]).flatten() for k in a if k.startswith("model.")]).norm()
    ema_moved = torch.cat([(a[k] - start[k]).flatten() for k in a if k.startswith("ema.module.")]).norm()
    ema_gap = torch.cat([(a[k] - b[k]).flatten() for k in a if k.startswith("ema.module.")]).norm()
    assert moved > 0 and ema_moved > 0
    assert gap < 0.5 * moved, (gap, moved)  # continued from step 4, not restarted
    assert ema_gap < 0.5 * ema_moved, (ema_gap, ema_moved)


def run_cli_failing(name: str, *args: str) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    proc = subprocess.run([str(BIN / name), *args], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode != 0, f"{name} {args} should have failed"
    return proc.stdout + proc.stderr


@pytest.mark.parametrize(
    "flag, message",
    [
        ("--policy.k=-1", "`k` must be > 0, got -1.0"),
        ("--policy.num_inference_steps=0", "`num_inference_steps` must be an integer >= 1, got 0"),
        ("--policy.tactile_encoder=transformer", "`tactile_encoder` must be one of ('auto', 'mlp', 'conv', 'pca')"),
    ],
)
def test_invalid_policy_field_is_named_by_lerobot_train(flag, message, tiny_state_dataset, tmp_path):
    out = run_cli_failing(
        "lerobot-train",
        *TINY_POLICY,
        flag,
        "--dataset.repo_id=local/tiny_pusht",
        f"--dataset.root={tiny_state_dataset}",
        f"--output_dir={tmp_path / 'train'}",
        "--steps=1",
    )
    assert message in out
    assert "Couldn't instantiate class TDPConfig" not in out


def test_invalid_policy_field_is_named_by_lerobot_eval(tiny_state_dataset, tmp_path):
    train(tiny_state_dataset, tmp_path / "train", 1)
    out = run_cli_failing(
        "lerobot-eval",
        f"--policy.path={_checkpoint(tmp_path / 'train', 1)}",
        "--env.type=pusht",
        "--policy.warm_start_strength=2",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        f"--output_dir={tmp_path / 'eval'}",
    )
    assert "`warm_start_strength` must be in (0, 1], got 2.0" in out
