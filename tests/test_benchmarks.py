"""Benchmark pieces (metrics, results schema) and a smoke run of examples/benchmark_pusht.py."""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lerobot_tdp.benchmarks import (
    episode_lengths_from_recording,
    markdown_table,
    scores_from_eval,
    train_samples_per_s,
    validate_results,
    write_results,
)

from .conftest import write_pusht_like_dataset

ROOT = Path(__file__).resolve().parents[1]


def _eval_info(successes, max_rewards):
    return {
        "overall": {"pc_success": 100.0 * np.mean(successes), "avg_max_reward": float(np.mean(max_rewards))},
        "per_task": [{"metrics": {"successes": successes, "max_rewards": max_rewards}}],
    }


def test_scores_average_steps_over_successful_episodes_only():
    info = _eval_info([True, False, True], [1.0, 0.4, 1.0])
    scores = scores_from_eval(info, [100, 300, 140])
    assert scores == {"pc_success": pytest.approx(200 / 3), "avg_max_reward": pytest.approx(0.8),
                      "mean_steps_success": 120.0}
    assert math.isnan(scores_from_eval(_eval_info([False], [0.1]), [300])["mean_steps_success"])
    with pytest.raises(ValueError, match="2 episode lengths for 3"):
        scores_from_eval(info, [1, 2])


def test_episode_lengths_follow_lerobot_eval_batch_order(tmp_path):
    # env_0 recorded episodes 0 and 2 of the eval, env_1 episodes 1 and 3
    write_pusht_like_dataset(tmp_path / "rec" / "env_0", num_episodes=2, episode_length=5)
    write_pusht_like_dataset(tmp_path / "rec" / "env_1", num_episodes=2, episode_length=7)
    assert episode_lengths_from_recording(tmp_path / "rec", 4, batch_size=2) == [5, 7, 5, 7]
    with pytest.raises(ValueError, match="needs 3"):
        episode_lengths_from_recording(tmp_path / "rec", 6, batch_size=2)


def test_train_samples_per_s_reads_lerobot_train_logs():
    log = "step:5 smp/s:40 loss:1\nstep:10 smp/s:60 loss:1\nstep:15 smp/s:80\n"
    assert train_samples_per_s(log) == 70.0
    with pytest.raises(ValueError, match="smp/s"):
        train_samples_per_s("nothing here")


def _results():
    scores = {"pc_success": 40.0, "avg_max_reward": 0.7, "mean_steps_success": 130.0}
    return {
        "command": "python examples/benchmark_pusht.py --tier=cpu", "machine": "x86_64, 2 CPU cores",
        "date": "2026-12-14", "dataset": {"episodes": 100}, "budget": {"steps": 6000},
        "policies": {"tdp": {"clean": dict(scores), "disturbed": dict(scores),
                             "latency_ms": {"mean": 2.0, "p99": 5.0, "max": 6.0}, "train_samples_per_s": 300.0}},
    }


def test_results_schema_accepts_the_documented_shape_and_names_what_is_wrong(tmp_path):
    validate_results(_results())
    write_results(_results(), tmp_path / "pusht_cpu.json")
    assert json.loads((tmp_path / "pusht_cpu.json").read_text()) == _results()
    assert "| tdp | 40.0 | 0.700 | 130.0 |" in (tmp_path / "pusht_cpu.md").read_text()
    broken = copy.deepcopy(_results())
    del broken["policies"]["tdp"]["disturbed"]["avg_max_reward"]
    with pytest.raises(ValueError, match=r"\['tdp'\]\['disturbed'\]\['avg_max_reward'\]"):
        validate_results(broken)
    broken = copy.deepcopy(_results())
    broken["policies"]["tdp"]["latency_ms"].pop("p99")
    with pytest.raises(ValueError, match="latency_ms"):
        validate_results(broken)
    with pytest.raises(ValueError, match="results\\['machine'\\]"):
        validate_results({**_results(), "machine": None})


def test_markdown_table_shows_missing_steps_as_a_dash():
    results = _results()
    results["policies"]["tdp"]["clean"]["mean_steps_success"] = float("nan")
    assert "| tdp | 40.0 | 0.700 | – |" in markdown_table(results)


@pytest.mark.e2e
def test_benchmark_script_smoke_run(tmp_path):
    results_path = tmp_path / "pusht_smoke.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "benchmark_pusht.py"), "--tier=smoke", f"--work_dir={tmp_path / 'work'}",
         f"--results={results_path}"],
        capture_output=True, text=True, timeout=900, cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = json.loads(results_path.read_text())
    validate_results(results)
    assert set(results["policies"]) == {
        "tdp", "tdp_ddim10", "tdp_warm_start", "diffusion", "diffusion_ddim2", "diffusion_ddpm100",
        "tdp_stream_only", "tdp_open_loop_stream", "tdp_diffusion_only",
    }
    assert results["dataset"]["episodes"] == 3
    # inference variants share trained weights: same training throughput figure within a run
    assert results["policies"]["tdp"]["train_samples_per_s"] == results["policies"]["tdp_ddim10"]["train_samples_per_s"]
    # DDPM-100 boundary ticks cost far more than DDIM-2 ones on the same weights
    assert results["policies"]["diffusion_ddpm100"]["latency_ms"]["max"] > results["policies"]["diffusion_ddim2"]["latency_ms"]["max"]
    assert len(results["policies"]["tdp"]["latency_ms"]["ticks_ms"]) == 16
    for figure in ("scores", "latency"):
        out = tmp_path / f"{figure}.png"
        plot = subprocess.run([sys.executable, str(ROOT / "examples" / "plot_results.py"), figure, str(results_path),
                               f"--out={out}"], capture_output=True, text=True, timeout=300, cwd=ROOT)
        assert plot.returncode == 0, plot.stderr[-3000:]
        assert out.stat().st_size > 10_000


@pytest.mark.e2e
def test_tactile_benchmark_smoke_run_and_tube_figure(tmp_path):
    results_path = tmp_path / "tactile_smoke.json"
    work = tmp_path / "work"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "benchmark_tactile.py"), "--tier=smoke", f"--work_dir={work}",
         f"--output={results_path}"],
        capture_output=True, text=True, timeout=900, cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = json.loads(results_path.read_text())
    validate_results(results)
    assert set(results["policies"]) == {"tdp", "tdp_warm_start", "tdp_stream_only", "tdp_no_tactile",
                                        "tdp_no_tactile_warm_start"}
    out = tmp_path / "tube.png"
    plot = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "plot_results.py"), "tube",
         f"--checkpoint={work / 'train' / 'tdp' / 'checkpoints' / 'last' / 'pretrained_model'}",
         f"--dataset={work / 'data'}", "--episode=0", "--chunk=1", f"--out={out}"],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )
    assert plot.returncode == 0, plot.stderr[-3000:]
    assert out.stat().st_size > 10_000
