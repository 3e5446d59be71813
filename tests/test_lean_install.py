"""A core install (no simulator extras) trains and runs a policy, and entry points that need a simulator name
the extra to install. Simulated by making gym-pusht, pymunk, shapely, mujoco, pygame and gymnasium-robotics
unimportable."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from .test_cli_e2e import BIN, TINY_POLICY

pytestmark = pytest.mark.e2e
LEAN = Path(__file__).parent / "lean_env"


def lean_env(tmp_path):
    return {
        **os.environ,
        "PYTHONPATH": str(LEAN),
        "LEAN_ENV_LOG": str(tmp_path / "imports.log"),
        "HF_HUB_OFFLINE": "1",
        "HF_DATASETS_OFFLINE": "1",
    }


def test_core_install_trains_and_acts_without_importing_a_simulator(tiny_state_dataset, tmp_path):
    env = lean_env(tmp_path)
    out = tmp_path / "train"
    proc = subprocess.run(
        [
            str(BIN / "lerobot-train"),
            *TINY_POLICY,
            "--dataset.repo_id=local/tiny_pusht",
            f"--dataset.root={tiny_state_dataset}",
            f"--output_dir={out}",
            "--steps=2",
            "--batch_size=4",
            "--num_workers=0",
            "--save_freq=2",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    script = f"""
import sys, torch
from lerobot.datasets import LeRobotDataset
from lerobot.policies.factory import make_pre_post_processors
from lerobot_tdp import TDPPolicy
ckpt = "{out}/checkpoints/last/pretrained_model"
policy = TDPPolicy.from_pretrained(ckpt)
pre, post = make_pre_post_processors(policy.config, pretrained_path=ckpt)
ds = LeRobotDataset("local/tiny_pusht", root="{tiny_state_dataset}")
for i in range(10):  # acting on recorded observations, one tick each
    frame = ds[i]
    obs = {{k: frame[k].unsqueeze(0) for k in ("observation.state", "observation.environment_state")}}
    action = post(policy.select_action(pre(obs)))
    assert action.shape == (1, 2) and torch.isfinite(action).all()
blocked = [m for m in ("gym_pusht", "pymunk", "shapely", "mujoco", "pygame", "gymnasium_robotics") if m in sys.modules]
assert not blocked, blocked
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr[-3000:]
    assert not (tmp_path / "imports.log").exists(), (tmp_path / "imports.log").read_text()  # nothing even tried


@pytest.mark.parametrize(
    "task, extra", [("tactile_grasp", "tactile"), ("pusht", "pusht"), ("fetch_pick_place", "robotics")]
)
def test_collect_names_the_extra_a_task_needs(task, extra, tmp_path):
    proc = subprocess.run(
        [str(BIN / "lerobot-tdp-collect"), f"--task={task}", f"--root={tmp_path / 'd'}", "--num_episodes=1"],
        capture_output=True,
        text=True,
        env=lean_env(tmp_path),
        timeout=300,
    )
    assert proc.returncode == 2
    assert f"pip install 'lerobot_policy_tdp[{extra}]'" in proc.stderr


def test_env_types_register_without_a_simulator_and_name_the_extra_when_made(tmp_path):
    code = (
        "import lerobot_tdp; from lerobot_tdp.envs.configs import TactileGraspEnvConfig\n"
        "config = TactileGraspEnvConfig()  # registered and parsed without MuJoCo\n"
        "config.create_envs(1)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=lean_env(tmp_path), timeout=300
    )
    assert proc.returncode != 0 and "pip install 'lerobot_policy_tdp[tactile]'" in proc.stderr
    assert "TactileGraspEnvConfig()" not in proc.stderr.splitlines()[-1]  # it failed at create_envs, not before
