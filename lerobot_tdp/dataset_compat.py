"""LeRobot 0.6.x with ``datasets`` >= 4.4: delta queries that read only the column they ask for.

``LeRobotDataset.__getitem__`` gathers each delta window (``--policy`` delta timestamps: 16 future actions, past
observations) with ``DatasetReader._query_hf_dataset``. In LeRobot 0.6.x that reads ``hf_dataset[key][rows]``; the
custom transform LeRobot sets on the dataset (``hf_transform_to_torch``) turns off ``datasets``' lazy single-column
path from 4.4 on, so every window converts whole rows: a 16-action window of the tactile grasp data also converts
sixteen 2,304-float tactile vectors it then throws away. Upstream fixed it in LeRobot 0.7 (huggingface/lerobot
#2895, #4392) by querying a ``select_columns`` view of the one key; this module gives 0.6.x the same read.

The outputs are the same tensors (``tests/test_dataset_compat.py`` compares them key by key on windows that cross
episode ends); only what is decoded on the way changes. It is installed when ``lerobot_tdp`` is imported (which
LeRobot's CLIs do through the plugin loader), only where LeRobot lacks the fix (its ``DatasetReader`` has no
``_column_view``), and ``LEROBOT_TDP_COLUMN_QUERIES=0`` leaves LeRobot's own query in place. ``lerobot-train``'s
data workers are spawned processes that unpickle the dataset without importing the plugin, so each reader made
while it is installed also carries the query as an attribute: unpickling it imports this module (and installs it).
"""

from __future__ import annotations

import functools
import logging
import os

import torch

ENV_SWITCH = "LEROBOT_TDP_COLUMN_QUERIES"
_ORIGINAL = "_lerobot_tdp_original_query_hf_dataset"
_ORIGINAL_INIT = "_lerobot_tdp_original_init"


def _relative_rows(reader, absolute: list[int]) -> list[int]:
    mapping = reader._absolute_to_relative_idx
    return absolute if mapping is None else [mapping[i] for i in absolute]


def column_view(reader, key: str):
    """A cached ``select_columns`` view of ``reader.hf_dataset`` holding only ``key`` (zero-copy; LeRobot's
    column-wise transform stays on it). Rebuilt when the dataset or its transform is replaced."""
    hf_dataset = reader.hf_dataset
    transform = hf_dataset.format["format_kwargs"].get("transform")
    cache = reader.__dict__.get("_lerobot_tdp_column_views")
    if cache is None or cache["source"] is not hf_dataset or cache["transform"] is not transform:
        cache = {"source": hf_dataset, "transform": transform, "views": {}}
        reader.__dict__["_lerobot_tdp_column_views"] = cache
    views = cache["views"]
    if key not in views:
        views[key] = hf_dataset.select_columns(key)
    return views[key]


def query_hf_dataset_by_column(reader, query_indices: dict[str, list[int]]) -> dict[str, torch.Tensor]:
    """``DatasetReader._query_hf_dataset`` of LeRobot 0.6.x, reading each key through its own column view:
    ``{key: (len(rows), *shape)}`` for every non-video key of ``query_indices`` (absolute frame indices)."""
    result = {}
    for key, absolute in query_indices.items():
        if key in reader._meta.video_keys:
            continue
        rows = _relative_rows(reader, absolute)
        result[key] = torch.stack(column_view(reader, key)[rows][key])  # (len(rows), *shape)
    return result


def _init_carrying_column_query(reader, *args, **kwargs) -> None:
    """LeRobot's ``DatasetReader.__init__``, then the column query as an instance attribute (it pickles by name,
    so a spawned data worker that unpickles the reader imports this module and reads by column too)."""
    from lerobot.datasets.dataset_reader import DatasetReader

    DatasetReader.__dict__[_ORIGINAL_INIT](reader, *args, **kwargs)
    reader._query_hf_dataset = functools.partial(query_hf_dataset_by_column, reader)


def needs_column_queries() -> bool:
    """True where LeRobot's reader is 0.6.x's (a ``_query_hf_dataset`` and no ``_column_view`` of its own)."""
    try:
        from lerobot.datasets.dataset_reader import DatasetReader
    except ImportError:  # a LeRobot without this module: nothing to change
        return False
    return hasattr(DatasetReader, "_query_hf_dataset") and not hasattr(DatasetReader, "_column_view")


def install_column_queries() -> bool:
    """Route LeRobot 0.6.x's delta queries through :func:`query_hf_dataset_by_column`; idempotent.
    Returns whether it is installed (False where LeRobot has the fix or ``LEROBOT_TDP_COLUMN_QUERIES=0``)."""
    if os.environ.get(ENV_SWITCH, "1") == "0" or not needs_column_queries():
        return False
    from lerobot.datasets.dataset_reader import DatasetReader

    if not hasattr(DatasetReader, _ORIGINAL):
        setattr(DatasetReader, _ORIGINAL, DatasetReader._query_hf_dataset)
        setattr(DatasetReader, _ORIGINAL_INIT, DatasetReader.__init__)
        # the class method serves readers in this process; the attribute __init__ sets travels to spawned workers
        DatasetReader._query_hf_dataset = query_hf_dataset_by_column
        DatasetReader.__init__ = _init_carrying_column_query
        logging.getLogger(__name__).debug(
            "lerobot_tdp: delta queries read one column each (%s=0 to turn off)", ENV_SWITCH
        )
    return True


def lerobot_query_hf_dataset():
    """LeRobot's own ``DatasetReader._query_hf_dataset``, installed or not (benchmarks compare the two reads)."""
    from lerobot.datasets.dataset_reader import DatasetReader

    return DatasetReader.__dict__.get(_ORIGINAL, DatasetReader._query_hf_dataset)


def uninstall_column_queries() -> None:
    """Put LeRobot's own ``_query_hf_dataset`` and ``__init__`` back (tests compare the two reads); readers made
    while it was installed keep the column query they carry."""
    from lerobot.datasets.dataset_reader import DatasetReader

    original = DatasetReader.__dict__.get(_ORIGINAL)
    if original is not None:
        DatasetReader._query_hf_dataset = original
        DatasetReader.__init__ = DatasetReader.__dict__[_ORIGINAL_INIT]
        delattr(DatasetReader, _ORIGINAL)
        delattr(DatasetReader, _ORIGINAL_INIT)
