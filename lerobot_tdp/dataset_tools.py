"""Reading and converting LeRobot datasets for TDP: a feature's frames straight from the parquet files (to fit
the PCA tactile encoder), the tactile layout a dataset declares, and the converter that gives LeRobot's
Diffusion Policy a feature (the tactile vector) as ``observation.environment_state`` (``lerobot-tdp-convert``)."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass, field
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
    source_keys: tuple[str, ...] = ("observation.environment_state", "observation.tactile"),
    overwrite: bool = False,
) -> Path:
    """Copy the dataset at ``root`` to ``output_root`` with ``source_keys`` concatenated, in order, into
    ``observation.environment_state``: the one low-dimensional input besides the robot state that LeRobot's
    Diffusion Policy reads. "DP given touch": the object's position and the tactile vector. The sources are
    removed. Each part keeps its own statistics; a tactile part is pooled per channel (over pads and taxels, when
    the feature declares its layout) and floored as TDP normalises tactile vectors, so that a never-touched taxel
    does not reach DP divided by 1e-8 either. Uses LeRobot's ``modify_features`` (twice when the environment state
    is itself a source: it adds no feature that already exists)."""
    from lerobot.configs import NormalizationMode
    from lerobot.datasets import LeRobotDataset
    from lerobot.datasets.dataset_tools import modify_features
    from lerobot.datasets.io_utils import write_stats

    from .processor_tdp import floor_spread, pool_per_channel

    env_key = "observation.environment_state"
    root, output_root = Path(root), Path(output_root)
    source = LeRobotDataset(repo_id=f"local/{root.name}", root=root)
    features = source.meta.features
    missing = [k for k in source_keys if k not in features]
    if missing:
        raise ValueError(f"Dataset {root} has no {missing}; its features are {sorted(features)}.")
    if env_key in features and env_key not in source_keys:
        raise ValueError(f"Dataset {root} already has '{env_key}': list it in source_keys to keep it in front.")
    if output_root.exists():
        if not overwrite:
            raise FileExistsError(f"{output_root} already exists; pass overwrite=True to replace it.")
        shutil.rmtree(output_root)
    values = np.concatenate([feature_frames(root, k) for k in source_keys], axis=1)  # (N, ΣD), copy order
    parts = []
    for key in source_keys:
        stats = {s: np.asarray(v, dtype=np.float64) for s, v in source.meta.stats[key].items()}
        layout = layout_from_feature(features[key])
        if layout is not None or key.startswith("observation.tactile"):
            stats = pool_per_channel(stats, layout or (1, 1, 1, int(np.prod(features[key]["shape"]))))
        for mode in (NormalizationMode.MIN_MAX, NormalizationMode.QUANTILES, NormalizationMode.MEAN_STD):
            floor_spread(stats, mode, 0.05)
        parts.append(stats)
    env_stats = {name: np.concatenate([p[name] for p in parts]) for name in parts[0] if name != "count"}
    env_stats["count"] = parts[0].get("count", np.array([len(values)]))
    info = {"dtype": "float32", "shape": (values.shape[1],), "names": None, "info": {"concatenated": list(source_keys)}}
    staging = output_root.with_name(output_root.name + ".stage")
    shutil.rmtree(staging, ignore_errors=True)
    first = source
    if env_key in features:
        first = modify_features(source, remove_features=[env_key], output_dir=staging, repo_id=f"local/{staging.name}")
    rest = [k for k in source_keys if k != env_key]
    converted = modify_features(
        first,
        add_features={env_key: (values, info)},
        remove_features=rest or None,
        output_dir=output_root,
        repo_id=f"local/{output_root.name}",
    )
    shutil.rmtree(staging, ignore_errors=True)
    stats = {
        k: {s: np.asarray(v) for s, v in entry.items()}
        for k, entry in source.meta.stats.items()
        if k not in source_keys
    }
    stats[env_key] = env_stats
    write_stats(stats, output_root)
    note = {
        "source": str(root),
        "environment_state": list(source_keys),
        "stats": "each part's own; tactile parts pooled per channel and floored as TDP normalises them",
    }
    (output_root / "meta" / "conversion.json").write_text(json.dumps(note, indent=1))
    return Path(converted.root)


@dataclass
class ConvertConfig:
    # Source LeRobot dataset (a folder holding meta/info.json).
    root: Path | None = None
    # Where the converted dataset is written; must not exist unless overwrite=true.
    output_root: Path | None = None
    # The features concatenated, in order, into observation.environment_state (they are removed).
    source_keys: list[str] = field(default_factory=lambda: ["observation.environment_state", "observation.tactile"])
    overwrite: bool = False

    def __post_init__(self):
        if self.root is None or self.output_root is None:
            raise ValueError("--root and --output_root are required.")
        self.root, self.output_root = Path(self.root), Path(self.output_root)
        if not (self.root / "meta" / "info.json").exists():
            raise ValueError(f"--root={self.root} is not a LeRobot dataset (no meta/info.json).")


def convert_cli() -> None:
    """``lerobot-tdp-convert --root=SRC --output_root=DST``: the object position and the tactile vector as one
    ``observation.environment_state``, for LeRobot's Diffusion Policy (evaluate it on the tactile grasp task with
    ``--env.environment_state=object_tactile``)."""
    import sys

    import draccus

    try:
        cfg = draccus.parse(ConvertConfig)
        out = as_environment_state(cfg.root, cfg.output_root, tuple(cfg.source_keys), cfg.overwrite)
    except draccus.utils.ParsingError as e:
        print(f"lerobot-tdp-convert: error: {e.__cause__ or e}", file=sys.stderr)
        sys.exit(2)
    except (ValueError, FileExistsError) as e:
        print(f"lerobot-tdp-convert: error: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"Wrote {out}: observation.environment_state = {' + '.join(cfg.source_keys)}.")
