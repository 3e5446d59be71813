"""Reading and converting LeRobot datasets for TDP: a feature's frames straight from the parquet files (to fit
the PCA tactile encoder), the tactile layout a dataset declares, and the converter that gives LeRobot's
Diffusion Policy a feature (the tactile vector) as ``observation.environment_state`` (``lerobot-tdp-convert``)."""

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


def as_environment_state(
    root: str | Path,
    output_root: str | Path,
    source_key: str = "observation.tactile",
    keep_source: bool = False,
    overwrite: bool = False,
) -> Path:
    """Copy the dataset at ``root`` to ``output_root`` with ``source_key`` as ``observation.environment_state``,
    the one low-dimensional input besides the robot state that LeRobot's Diffusion Policy reads (and needs, when
    there is no camera). "DP given touch": the tactile vector moved there, its statistics pooled per channel
    (over pads and taxels, when the feature declares its layout) and floored as TDP normalises tactile vectors,
    so that a never-touched taxel does not reach DP divided by 1e-8 either. "DP blind":
    ``source_key="observation.state", keep_source=True`` duplicates the proprioception, adding no information.
    Uses LeRobot's ``modify_features``."""
    from lerobot.configs import NormalizationMode
    from lerobot.datasets import LeRobotDataset
    from lerobot.datasets.dataset_tools import modify_features
    from lerobot.datasets.io_utils import write_stats

    from .processor_tdp import floor_spread, pool_per_channel

    env_key = "observation.environment_state"
    root, output_root = Path(root), Path(output_root)
    source = LeRobotDataset(repo_id=f"local/{root.name}", root=root)
    features = source.meta.features
    if source_key not in features:
        raise ValueError(f"Dataset {root} has no '{source_key}'; its features are {sorted(features)}.")
    if env_key in features:
        raise ValueError(f"Dataset {root} already has '{env_key}'; LeRobot's DP reads a single environment state.")
    if output_root.exists():
        if not overwrite:
            raise FileExistsError(f"{output_root} already exists; pass overwrite=True to replace it.")
        shutil.rmtree(output_root)
    info = dict(features[source_key])
    values = feature_frames(root, source_key)  # (N, D), in the order modify_features copies the data
    remove = [] if keep_source else [source_key]
    converted = modify_features(
        source,
        add_features={env_key: (values, info)},
        remove_features=remove or None,
        output_dir=output_root,
        repo_id=f"local/{output_root.name}",
    )
    stats = {
        k: {s: np.asarray(v) for s, v in entry.items()}
        for k, entry in source.meta.stats.items()
        if k != source_key or keep_source
    }
    env_stats = {s: np.asarray(v, dtype=np.float64) for s, v in source.meta.stats[source_key].items()}
    tactile = layout_from_feature(info) is not None or source_key.startswith("observation.tactile")
    if tactile:
        env_stats = pool_per_channel(env_stats, layout_from_feature(info) or (1, 1, 1, int(np.prod(info["shape"]))))
    for mode in (NormalizationMode.MIN_MAX, NormalizationMode.QUANTILES, NormalizationMode.MEAN_STD):
        floor_spread(env_stats, mode, 0.05)
    stats[env_key] = env_stats
    write_stats(stats, output_root)
    (output_root / "meta" / "conversion.json").write_text(
        json.dumps(
            {
                "source": str(root),
                "environment_state": source_key,
                "kept_source": keep_source,
                "stats": "pooled per channel and floored as TDP normalises tactile vectors"
                if tactile
                else "the source's, floored as TDP's normaliser floors them",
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
    # The feature that becomes observation.environment_state.
    source_key: str = "observation.tactile"
    # Keep it under its own key too (copy instead of move).
    keep_source: bool = False
    overwrite: bool = False

    def __post_init__(self):
        if self.root is None or self.output_root is None:
            raise ValueError("--root and --output_root are required.")
        self.root, self.output_root = Path(self.root), Path(self.output_root)
        if not (self.root / "meta" / "info.json").exists():
            raise ValueError(f"--root={self.root} is not a LeRobot dataset (no meta/info.json).")


def convert_cli() -> None:
    """``lerobot-tdp-convert --root=SRC --output_root=DST [--source_key=observation.tactile]``: a feature as
    ``observation.environment_state``, for LeRobot's Diffusion Policy (evaluate it on the tactile grasp task with
    ``--env.environment_state=tactile``, or ``agent_pos`` after ``--source_key=observation.state
    --keep_source=true``)."""
    import sys

    import draccus

    try:
        cfg = draccus.parse(ConvertConfig)
        out = as_environment_state(cfg.root, cfg.output_root, cfg.source_key, cfg.keep_source, cfg.overwrite)
    except draccus.utils.ParsingError as e:
        print(f"lerobot-tdp-convert: error: {e.__cause__ or e}", file=sys.stderr)
        sys.exit(2)
    except (ValueError, FileExistsError) as e:
        print(f"lerobot-tdp-convert: error: {e}", file=sys.stderr)
        sys.exit(2)
    print(
        f"Wrote {out}: {cfg.source_key} is {'copied to' if cfg.keep_source else 'now'} observation.environment_state."
    )
