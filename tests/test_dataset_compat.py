"""lerobot_tdp.dataset_compat: LeRobot 0.6.x's delta windows read through one-column views give the same tensors
as LeRobot's own query, decode only the column they ask for, and can be turned off."""

import pickle
import subprocess
import sys

import pytest
import torch
from lerobot.datasets import LeRobotDataset
from lerobot.datasets.dataset_reader import DatasetReader

from lerobot_tdp import dataset_compat
from lerobot_tdp.dataset_compat import ENV_SWITCH, install_column_queries, query_hf_dataset_by_column

FPS = 10
DELTAS = {
    "observation.state": [-0.1, 0.0],
    "observation.image": [-0.1, 0.0],
    "action": [i / FPS for i in range(16)],  # runs past the end of every 20-frame episode
}


@pytest.fixture
def lerobot_query():
    """LeRobot's own ``_query_hf_dataset`` in place for the test, the column query back afterwards."""
    dataset_compat.uninstall_column_queries()
    yield DatasetReader._query_hf_dataset
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv(ENV_SWITCH, raising=False)
        assert install_column_queries()


def items(root, indices, episodes=None):
    ds = LeRobotDataset("local/tiny_pusht", root=root, delta_timestamps=DELTAS, episodes=episodes)
    return [ds[i] for i in indices]


def test_installed_where_lerobot_lacks_column_views():
    assert dataset_compat.needs_column_queries()  # LeRobot 0.6.x, as pyproject pins
    assert DatasetReader._query_hf_dataset is query_hf_dataset_by_column
    assert install_column_queries()  # idempotent: the original stays the one saved first
    assert dataset_compat.lerobot_query_hf_dataset() is not query_hf_dataset_by_column


@pytest.mark.parametrize("episodes", [None, [0, 2]])  # [0, 2]: absolute frame indices differ from rows
def test_column_query_gives_lerobots_tensors(tiny_image_dataset, lerobot_query, episodes):
    indices = [0, 5, 19, 20, 39] if episodes is None else [0, 19, 20, 39]  # episode starts and ends
    expected = items(tiny_image_dataset, indices, episodes)
    install_column_queries()
    got = items(tiny_image_dataset, indices, episodes)
    for want, have in zip(expected, got, strict=True):
        assert want.keys() == have.keys()
        for key, value in want.items():
            if isinstance(value, torch.Tensor):
                assert value.shape == have[key].shape, key
                assert torch.equal(value, have[key]), key
            else:
                assert value == have[key], key
    assert got[0]["action"].shape == (16, 2) and got[0]["observation.image"].shape == (2, 3, 96, 96)


def count_decoded(root, column) -> int:
    """Frames of ``column`` LeRobot's transform converts to fetch one item (its base row and delta windows)."""
    ds = LeRobotDataset("local/tiny_pusht", root=root, delta_timestamps=DELTAS)
    hf = ds.hf_dataset
    transform = hf.format["format_kwargs"]["transform"]
    seen = []

    def counting(batch):
        seen.append(len(batch.get(column, ())))
        return transform(batch)

    hf.set_transform(counting)
    ds[5]
    return sum(seen)


def test_column_query_decodes_only_its_column(tiny_image_dataset, lerobot_query):
    whole_rows = count_decoded(tiny_image_dataset, "observation.image")
    install_column_queries()
    one_column = count_decoded(tiny_image_dataset, "observation.image")
    # the base row and the 2-frame image window, against those plus the image of every state and action row
    assert one_column == 1 + 2
    assert whole_rows == 1 + 2 + 2 + 16


def test_switch_leaves_lerobots_query(monkeypatch, lerobot_query):
    monkeypatch.setenv(ENV_SWITCH, "0")
    assert not install_column_queries()
    assert DatasetReader._query_hf_dataset is lerobot_query


def test_a_spawned_worker_that_unpickles_the_dataset_reads_by_column_too(tiny_image_dataset, tmp_path):
    """lerobot-train's data workers are spawned: a fresh interpreter that unpickles the dataset, without importing
    the plugin first, must still read by column (and get the same item)."""
    ds = LeRobotDataset("local/tiny_pusht", root=tiny_image_dataset, delta_timestamps=DELTAS)
    path = tmp_path / "dataset.pkl"
    path.write_bytes(pickle.dumps(ds))
    expected = ds[5]["action"]
    worker = (
        "import pickle, sys, torch\n"
        f"ds = pickle.loads(open({str(path)!r}, 'rb').read())\n"
        "from lerobot.datasets.dataset_reader import DatasetReader\n"
        "print(ds.reader._query_hf_dataset.func.__qualname__, DatasetReader._query_hf_dataset.__qualname__)\n"
        f"torch.save(ds[5]['action'], {str(tmp_path / 'action.pt')!r})\n"
    )
    out = subprocess.run([sys.executable, "-c", worker], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split()[-2:] == ["query_hf_dataset_by_column", "query_hf_dataset_by_column"], out.stdout
    assert torch.equal(torch.load(tmp_path / "action.pt"), expected)
