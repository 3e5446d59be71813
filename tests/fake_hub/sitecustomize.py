"""Loaded at interpreter start by the CLI subprocesses of tests/test_hub_cli.py (this folder is put on
PYTHONPATH): replaces huggingface_hub's network calls with a local folder, $FAKE_HUB_DIR.

- HfApi.create_repo / upload_folder / upload_file: the files land in $FAKE_HUB_DIR/<owner>__<name>/ and each
  call is appended to $FAKE_HUB_DIR/calls.jsonl.
- hf_hub_download / snapshot_download: served from the same folders (EntryNotFoundError when absent).
"""

import json
import os
import shutil
from fnmatch import fnmatch
from pathlib import Path
from types import SimpleNamespace

import huggingface_hub
import huggingface_hub.file_download
import huggingface_hub.hf_api
from huggingface_hub.errors import EntryNotFoundError, RepositoryNotFoundError

ROOT = Path(os.environ["FAKE_HUB_DIR"])


def _repo_dir(repo_id: str) -> Path:
    return ROOT / repo_id.replace("/", "__")


def _log(call: str, **fields):
    ROOT.mkdir(parents=True, exist_ok=True)
    with open(ROOT / "calls.jsonl", "a") as f:
        f.write(json.dumps({"call": call, **fields}) + "\n")


def create_repo(self, repo_id, *args, **kwargs):
    _repo_dir(repo_id).mkdir(parents=True, exist_ok=True)
    _log("create_repo", repo_id=repo_id)
    return SimpleNamespace(repo_id=repo_id, url=f"https://huggingface.co/{repo_id}")


def upload_folder(self, *, repo_id, folder_path, allow_patterns=None, ignore_patterns=None, **kwargs):
    files = []
    for path in sorted(Path(folder_path).rglob("*")):
        rel = path.relative_to(folder_path).as_posix()
        if path.is_dir() or (allow_patterns and not any(fnmatch(rel, p) for p in _as_list(allow_patterns))):
            continue
        if ignore_patterns and any(fnmatch(rel, p) for p in _as_list(ignore_patterns)):
            continue
        target = _repo_dir(repo_id) / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, target)
        files.append(rel)
    _log("upload_folder", repo_id=repo_id, files=files)
    return SimpleNamespace(repo_url=SimpleNamespace(url=f"https://huggingface.co/{repo_id}"), oid="0" * 40)


def upload_file(self, *, path_or_fileobj, path_in_repo, repo_id, **kwargs):
    target = _repo_dir(repo_id) / path_in_repo
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(path_or_fileobj, target)
    _log("upload_file", repo_id=repo_id, files=[path_in_repo])
    return SimpleNamespace(commit_url=f"https://huggingface.co/{repo_id}")


def _as_list(patterns):
    return [patterns] if isinstance(patterns, str) else list(patterns)


def hf_hub_download(repo_id, filename, *args, subfolder=None, **kwargs):
    if not _repo_dir(repo_id).is_dir():
        raise RepositoryNotFoundError(f"fake hub: no repo {repo_id}")
    path = _repo_dir(repo_id) / (f"{subfolder}/{filename}" if subfolder else filename)
    if not path.is_file():
        raise EntryNotFoundError(f"fake hub: {repo_id} has no {filename}")
    _log("hf_hub_download", repo_id=repo_id, files=[filename])
    return str(path)


def snapshot_download(repo_id, *args, **kwargs):
    if not _repo_dir(repo_id).is_dir():
        raise RepositoryNotFoundError(f"fake hub: no repo {repo_id}")
    _log("snapshot_download", repo_id=repo_id)
    return str(_repo_dir(repo_id))


for name, fn in (("create_repo", create_repo), ("upload_folder", upload_folder), ("upload_file", upload_file)):
    setattr(huggingface_hub.hf_api.HfApi, name, fn)
for module in (huggingface_hub, huggingface_hub.file_download):
    module.hf_hub_download = hf_hub_download
huggingface_hub.snapshot_download = snapshot_download
