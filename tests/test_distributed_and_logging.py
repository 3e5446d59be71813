"""lerobot-train under ``accelerate launch`` with two CPU processes (DDP, gloo) for each TDP input mode, and
the loss terms reaching Weights & Biases in offline mode."""

import contextlib
import glob
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from safetensors.torch import load_file

from .test_cli_e2e import BIN, TINY_POLICY, run_cli

# one xdist worker runs this file, so its module-scoped fixture is built once
pytestmark = [pytest.mark.e2e, pytest.mark.xdist_group("test_distributed_and_logging")]


@pytest.fixture(scope="module")
def tiny_tactile_dataset(tmp_path_factory):
    from lerobot_tdp.collect import collect, parse_args

    root = tmp_path_factory.mktemp("tactile") / "data"
    return collect(
        parse_args(
            [
                "--task=tactile_grasp",
                "--obs_type=state",
                "--num_episodes=1",
                "--seed=0",
                f"--root={root}",
                "--num_workers=1",
            ]
        )
    )


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _run_in_own_group(cmd: list[str], env: dict, timeout: float, log_path: Path) -> tuple[int | None, str]:
    """Run ``cmd`` in a session of its own, its output to ``log_path``; on timeout kill it and every process it
    started, and return (None, the output so far). torch's elastic agent starts each worker in a session of its own,
    so killing the group alone leaves a worker that waits on the other rank for ever (a pipe it held kept this
    helper waiting too, 26 min in CI on 2026-12-18)."""
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            family = psutil.Process(proc.pid).children(recursive=True)
            os.killpg(proc.pid, signal.SIGKILL)
            for child in family:
                with contextlib.suppress(psutil.NoSuchProcess):
                    child.kill()
            proc.wait()
            return None, log_path.read_text()
    return proc.returncode, log_path.read_text()


def test_a_run_past_its_timeout_is_killed_with_the_workers_in_sessions_of_their_own(tmp_path):
    # a worker in a session of its own that holds the output and outlives its parent, as torch's elastic agent's do
    script = "import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'], "
    script += "start_new_session=True); print('started', flush=True); time.sleep(600)"
    before = time.monotonic()
    returncode, log = _run_in_own_group([sys.executable, "-c", script], dict(os.environ), 3, tmp_path / "out.log")
    assert returncode is None and "started" in log
    assert time.monotonic() - before < 30
    sleepers = [p for p in psutil.process_iter(["cmdline"]) if "time.sleep(600)" in " ".join(p.info["cmdline"] or [])]
    assert not [p for p in sleepers if p.status() != psutil.STATUS_ZOMBIE], "a worker outlived the kill"


@pytest.mark.parametrize("mode", ["state", "image", "tactile"])
def test_two_process_ddp_training(mode, request, tmp_path):
    dataset = request.getfixturevalue(
        {"state": "tiny_state_dataset", "image": "tiny_image_dataset", "tactile": "tiny_tactile_dataset"}[mode]
    )
    # accelerate 1.x runs a single process for `--cpu`; `--multi_gpu` on a machine without visible GPUs
    # starts torchrun workers that use the CPU (gloo backend).
    # One thread per process and a port of its own: the suite's other worker shares the cores (pytest-xdist), and
    # once the image run hung for 600 s beside it on the default rendezvous port (it takes ~15 s alone).
    env = {
        **os.environ,
        "HF_HUB_OFFLINE": "1",
        "HF_DATASETS_OFFLINE": "1",
        "CUDA_VISIBLE_DEVICES": "",
        "OMP_NUM_THREADS": "1",
    }
    cmd = [
        str(BIN / "accelerate"),
        "launch",
        "--multi_gpu",
        "--num_processes=2",
        f"--main_process_port={_free_port()}",
        "--num_machines=1",
        "--mixed_precision=no",
        "--dynamo_backend=no",
        str(BIN / "lerobot-train"),
        *TINY_POLICY,
        "--dataset.repo_id=local/tiny",
        f"--dataset.root={dataset}",
        f"--output_dir={tmp_path / 'run'}",
        "--steps=3",
        "--batch_size=2",
        "--num_workers=0",
        "--log_freq=1",
        "--save_freq=3",
    ]
    # Twice in the suite's history a run trained to "End of training" and then hung in the two ranks' teardown
    # (gloo, inside accelerate / torch; the image run once, the tactile run once). One retry on a fresh port keeps
    # that upstream hang from failing the suite; a second hang, or any failure, still fails it.
    returncode, log = _run_in_own_group(cmd, env, timeout=150, log_path=tmp_path / "run1.log")
    if returncode is None and "End of training" in log:
        port_flag = next(i for i, a in enumerate(cmd) if a.startswith("--main_process_port="))
        cmd[port_flag] = f"--main_process_port={_free_port()}"
        shutil.rmtree(tmp_path / "run", ignore_errors=True)  # lerobot-train refuses an existing output folder
        returncode, log = _run_in_own_group(cmd, env, timeout=150, log_path=tmp_path / "run2.log")
    assert returncode is not None, f"ran past 150 s and was killed. Output:\n{log[-4000:]}"
    assert returncode == 0, log[-4000:]
    assert "Effective batch size: 2 x 2 = 4" in log, "two processes must share the batch"
    # LeRobot wraps the policy in DDP with find_unused_parameters=True; DDP reports that every parameter got
    # a gradient (all of TDP's modules take part in both loss terms).
    assert "did not find any unused parameters" in log
    assert "loss_stream" in log
    weights = load_file(tmp_path / "run" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors")
    assert not any(k.startswith("module.") for k in weights), "the saved policy must be unwrapped from DDP"


def test_wandb_offline_logs_both_loss_terms(tiny_state_dataset, tmp_path):
    from wandb.proto import wandb_internal_pb2
    from wandb.sdk.internal import datastore

    os.environ["WANDB_MODE"] = "offline"  # inherited by the subprocess
    try:
        run_cli(
            "lerobot-train",
            *TINY_POLICY,
            "--dataset.repo_id=local/tiny_pusht",
            f"--dataset.root={tiny_state_dataset}",
            f"--output_dir={tmp_path / 'run'}",
            "--steps=3",
            "--batch_size=4",
            "--num_workers=0",
            "--log_freq=1",
            "--save_freq=3",
            "--wandb.enable=true",
            "--wandb.mode=offline",
            "--wandb.disable_artifact=true",
        )
    finally:
        os.environ.pop("WANDB_MODE", None)
    (run_file,) = glob.glob(str(tmp_path / "run" / "wandb" / "offline-run-*" / "*.wandb"))
    store = datastore.DataStore()
    store.open_for_scan(run_file)
    logged: dict[str, list[float]] = {}
    while (data := store.scan_data()) is not None:
        record = wandb_internal_pb2.Record()
        record.ParseFromString(data)
        if record.WhichOneof("record_type") == "history":
            for item in record.history.item:
                logged.setdefault(item.key or "/".join(item.nested_key), []).append(float(item.value_json))
    for key in ("train/loss", "train/loss_diffusion", "train/loss_stream"):
        assert len(logged.get(key, [])) == 3, f"{key} not logged every step: {sorted(logged)}"
    for total, diffusion, stream in zip(
        logged["train/loss"], logged["train/loss_diffusion"], logged["train/loss_stream"], strict=True
    ):
        assert total == pytest.approx(diffusion + stream, rel=1e-4)  # stream_loss_weight = 1
