"""Reading and converting LeRobot datasets for TDP: a feature's frames straight from the parquet files (to fit
the PCA tactile encoder), the tactile layout a dataset declares, and the converter that gives LeRobot's
Diffusion Policy the tactile vector as ``observation.environment_state`` (``lerobot-tdp-convert``)."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def tactile_feature(layout: tuple[int, int, int, int], channels: list[str]) -> dict:
    """The dataset feature of a flat tactile vector, as lerobot-tdp-collect writes it: its (pads, channels,
    rows, cols) layout and channel names go under the feature's ``info`` (``names`` stays None, as for
    ``observation.environment_state``); ``layout_from_feature`` reads them back."""
    return {
        "dtype": "float32",
        "shape": (math.prod(layout),),
        "names": None,
        "info": {"tactile_layout": list(layout), "tactile_channels": list(channels)},
    }


def layout_from_feature(feature: dict) -> tuple[int, int, int, int] | None:
    """(pads, channels, rows, cols) declared by a dataset feature (see ``tactile_feature``) when its size
    matches; None otherwise."""
    info = feature.get("info")
    layout = tuple(int(d) for d in info.get("tactile_layout", ())) if isinstance(info, dict) else ()
    if len(layout) != 4 or math.prod(layout) != int(np.prod(feature["shape"])):
        return None
    return layout


def feature_frames(root: str | Path, key: str, max_frames: int | None = None) -> np.ndarray:
    """(N, D) float32 values of the vector feature ``key`` of the LeRobot dataset at ``root``, read from its
    parquet files; at most ``max_frames`` rows, evenly spaced over the whole dataset."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    files = sorted(Path(root).glob("data/**/*.parquet"))
    if not files:
        raise FileNotFoundError(f"No parquet data files under {Path(root) / 'data'}.")
    chunks = []
    for f in files:
        table = pq.read_table(f, columns=[key])
        column = table.column(key).combine_chunks()
        values = pc.list_flatten(column).to_numpy(zero_copy_only=False)
        chunks.append(values.reshape(len(column), -1))
    frames = np.concatenate(chunks).astype(np.float32)  # (N_all, D)
    if max_frames is not None and len(frames) > max_frames:
        frames = frames[np.linspace(0, len(frames) - 1, max_frames).round().astype(int)]
    return frames


def tactile_as_environment_state(
    root: str | Path, output_root: str | Path, tactile_key: str = "observation.tactile", overwrite: bool = False
) -> Path:
    """Copy the dataset at ``root`` to ``output_root`` with ``tactile_key`` moved to
    ``observation.environment_state``, the one low-dimensional input besides the robot state that LeRobot's
    Diffusion Policy reads: "DP given touch". Its statistics are pooled per channel (over pads and taxels, when
    the feature declares its layout) and floored as TDP normalises tactile vectors, so that a never-touched
    taxel does not reach DP divided by 1e-8 either. Uses LeRobot's ``modify_features``."""
    from lerobot.datasets import LeRobotDataset
    from lerobot.datasets.dataset_tools import modify_features
    from lerobot.datasets.io_utils import write_stats

    from .processor_tdp import floor_spread, pool_per_channel

    env_key = "observation.environment_state"
    root, output_root = Path(root), Path(output_root)
    source = LeRobotDataset(repo_id=f"local/{root.name}", root=root)
    features = source.meta.features
    if tactile_key not in features:
        raise ValueError(f"Dataset {root} has no '{tactile_key}'; its features are {sorted(features)}.")
    if env_key in features:
        raise ValueError(f"Dataset {root} already has '{env_key}'; LeRobot's DP reads a single environment state.")
    if output_root.exists():
        if not overwrite:
            raise FileExistsError(f"{output_root} already exists; pass overwrite=True to replace it.")
        shutil.rmtree(output_root)
    info = dict(features[tactile_key])
    layout = layout_from_feature(info) or (1, 1, 1, int(np.prod(info["shape"])))
    values = feature_frames(root, tactile_key)  # (N, D), in the order modify_features copies the data
    converted = modify_features(
        source,
        add_features={env_key: (values, info)},
        remove_features=[tactile_key],
        output_dir=output_root,
        repo_id=f"local/{output_root.name}",
    )
    stats = {
        k: {s: np.asarray(v) for s, v in entry.items()} for k, entry in source.meta.stats.items() if k != tactile_key
    }
    from lerobot.configs import NormalizationMode

    pooled = pool_per_channel(
        {s: np.asarray(v, dtype=np.float64) for s, v in source.meta.stats[tactile_key].items()}, layout
    )
    for mode in (NormalizationMode.MIN_MAX, NormalizationMode.QUANTILES, NormalizationMode.MEAN_STD):
        floor_spread(pooled, mode, 0.05)
    stats[env_key] = pooled
    write_stats(stats, output_root)
    (output_root / "meta" / "conversion.json").write_text(
        json.dumps(
            {
                "source": str(root),
                "moved": {tactile_key: env_key},
                "layout": list(layout),
                "stats": "pooled per channel and floored as TDP normalises tactile vectors",
            },
            indent=1,
        )
    )
    return Path(converted.root)


@dataclass
class ConvertConfig:
    # Source LeRobot dataset (a folder holding meta/info.json).
    root: Path | None = None
    # Where the converted dataset is written; must not exist unless overwrite=true.
    output_root: Path | None = None
    # The tactile feature moved to observation.environment_state.
    tactile_key: str = "observation.tactile"
    overwrite: bool = False

    def __post_init__(self):
        if self.root is None or self.output_root is None:
            raise ValueError("--root and --output_root are required.")
        self.root, self.output_root = Path(self.root), Path(self.output_root)
        if not (self.root / "meta" / "info.json").exists():
            raise ValueError(f"--root={self.root} is not a LeRobot dataset (no meta/info.json).")


def convert_cli() -> None:
    """``lerobot-tdp-convert --root=SRC --output_root=DST``: the tactile vector as
    ``observation.environment_state``, for LeRobot's Diffusion Policy (evaluate it with
    ``--env.tactile_as_environment_state=true``)."""
    import sys

    import draccus

    try:
        cfg = draccus.parse(ConvertConfig)
        out = tactile_as_environment_state(cfg.root, cfg.output_root, cfg.tactile_key, cfg.overwrite)
    except draccus.utils.ParsingError as e:
        print(f"lerobot-tdp-convert: error: {e.__cause__ or e}", file=sys.stderr)
        sys.exit(2)
    except (ValueError, FileExistsError) as e:
        print(f"lerobot-tdp-convert: error: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"Wrote {out}: {cfg.tactile_key} is now observation.environment_state.")
