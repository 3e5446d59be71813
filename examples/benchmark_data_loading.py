"""Data loading per training sample: LeRobot 0.6.x's delta query against lerobot_tdp's one-column query
(``lerobot_tdp/dataset_compat.py``), side by side in one process on the same dataset, indices and windows.

    python examples/benchmark_data_loading.py outputs/benchmark/tactile_grasp_cpu/data
    python examples/benchmark_data_loading.py outputs/benchmark/pusht_cpu_long/data --n-obs-steps=2

The windows are a TDP / Diffusion Policy training sample's: ``--n-obs-steps`` frames of every observation key
and ``--horizon`` actions. The two queries alternate in rounds over the same random indices, so load on the
machine hits both; the figure to compare is the ratio.
"""

from __future__ import annotations

import argparse
import functools
import json
import random
import statistics
import time
from pathlib import Path

from lerobot.datasets import LeRobotDataset

from lerobot_tdp import dataset_compat


def delta_timestamps(info: dict, n_obs_steps: int, horizon: int) -> dict[str, list[float]]:
    fps = info["fps"]
    observations = [k for k in info["features"] if k.startswith("observation.")]
    window = {k: [(i - n_obs_steps + 1) / fps for i in range(n_obs_steps)] for k in observations}
    return {**window, "action": [(i - n_obs_steps + 1) / fps for i in range(horizon)]}


def ms_per_item(ds: LeRobotDataset, indices: list[int]) -> float:
    start = time.perf_counter()
    for i in indices:
        ds[i]
    return (time.perf_counter() - start) / len(indices) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("root", type=Path, help="a LeRobot dataset directory (with meta/info.json)")
    parser.add_argument("--n-obs-steps", type=int, default=1)
    parser.add_argument("--horizon", type=int, default=16)
    parser.add_argument("--items", type=int, default=100, help="samples per round")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()

    info = json.loads((args.root / "meta" / "info.json").read_text())
    deltas = delta_timestamps(info, args.n_obs_steps, args.horizon)
    ds = LeRobotDataset("local/benchmark", root=args.root, delta_timestamps=deltas)
    rng = random.Random(0)
    queries = {
        "lerobot": dataset_compat.lerobot_query_hf_dataset(),
        "column": dataset_compat.query_hf_dataset_by_column,
    }
    times: dict[str, list[float]] = {name: [] for name in queries}
    for _ in range(args.rounds):
        indices = [rng.randrange(len(ds)) for _ in range(args.items)]
        for name, query in queries.items():
            ds.reader._query_hf_dataset = functools.partial(query, ds.reader)
            times[name].append(ms_per_item(ds, indices))

    widths = {k: v["shape"] for k, v in info["features"].items() if k in deltas}
    print(f"dataset {args.root} ({len(ds)} frames), windows {widths}, {args.rounds} x {args.items} samples")
    for name, values in times.items():
        spread = f"rounds {min(values):.2f} … {max(values):.2f}"
        print(f"{name:8s} ms per sample: median {statistics.median(values):6.2f}  ({spread})")
    ratio = statistics.median(times["lerobot"]) / statistics.median(times["column"])
    print(f"lerobot / column: {ratio:.1f}x")


if __name__ == "__main__":
    main()
