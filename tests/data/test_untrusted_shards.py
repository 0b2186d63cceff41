"""Datasets as untrusted input: every index a shard holds is checked on open (once, vectorised),
its arrays' sizes before they are read, and a manifest's shard paths stay inside the dataset
folder and name regular files."""

import json
import os
import shutil

import h5py
import numpy as np
import pytest

from mtgnav._io import sha256_file
from mtgnav.data.dataset import MTGDataset
from mtgnav.data.format import DatasetError, read_shard, shard_path, verify_shard


@pytest.fixture
def shard(tmp_path, tiny_dataset):
    """A copy of a shard of the session's tiny dataset."""
    path = tmp_path / "w0.h5"
    shutil.copy(tiny_dataset / "worlds" / "campus-0000.h5", path)
    return path


def overwrite(path, key, value):
    """Replace dataset ``key`` of shard ``path`` with ``value`` (any shape and dtype)."""
    with h5py.File(path, "a") as f:
        del f[key]
        f.create_dataset(key, data=value)


@pytest.mark.parametrize(
    "key, row, value, message",
    [
        ("samples/scans", 2, 1_000_000, r"samples/scans refers to index 1000000, outside 0\.\.\d+"),
        ("samples/odom", 0, -5_000_000, r"samples/odom refers to index -5000000, outside 0\.\.\d+"),
    ],
)
def test_an_index_outside_its_array_is_refused_on_open(shard, key, row, value, message):
    with h5py.File(shard, "r") as f:
        a = f[key][()]
    a[row, 1] = value
    overwrite(shard, key, a)
    with pytest.raises(DatasetError, match=message) as e:
        read_shard(shard)
    assert str(shard) in str(e.value)


def test_ground_truth_offsets_must_rise_from_zero_to_the_paths(shard):
    with h5py.File(shard, "r") as f:
        off = f["samples/gt_offsets"][()]
    overwrite(shard, "samples/gt_offsets", off[::-1].copy())
    with pytest.raises(DatasetError, match="gt_offsets"):
        read_shard(shard)


def test_per_sample_arrays_must_have_one_row_per_sample(shard):
    n = len(read_shard(shard).sample_pose)
    overwrite(shard, "samples/occlusion", np.zeros(n - 1, np.float32))
    with pytest.raises(DatasetError, match=f"samples/occlusion has {n - 1} rows, expected {n}"):
        read_shard(shard)


def test_an_index_array_of_floats_is_refused(shard):
    with h5py.File(shard, "r") as f:
        a = f["samples/scans"][()]
    overwrite(shard, "samples/scans", a.astype(np.float32))
    with pytest.raises(DatasetError, match="samples/scans must be an integer array"):
        read_shard(shard)


def test_an_array_larger_than_its_file_can_hold_is_refused_before_reading(shard):
    with h5py.File(shard, "a") as f:  # 10^12 declared elements, none written: a tiny file
        del f["samples/pose"]
        f.create_dataset("samples/pose", shape=(10**12, 3), dtype="f8", chunks=(1024, 3))
    assert shard.stat().st_size < 1_000_000
    with pytest.raises(DatasetError, match="a crafted shard"):
        read_shard(shard)


@pytest.fixture
def dataset(tmp_path, tiny_dataset):
    out = tmp_path / "ds"
    shutil.copytree(tiny_dataset, out)
    return out


def set_file(root, value):
    """Point the manifest's first world at ``value``; returns that world's entry."""
    path = root / "manifest.json"
    man = json.loads(path.read_text())
    man["worlds"][0]["file"] = value
    path.write_text(json.dumps(man))
    return man["worlds"][0]


@pytest.mark.parametrize(
    "value, message",
    [
        ("/dev/zero", "must be relative and inside the dataset folder"),
        ("../x.h5", "must be relative and inside the dataset folder"),
        ("worlds/../../x.h5", "must be relative and inside the dataset folder"),
    ],
)
def test_shard_paths_outside_the_folder_are_refused(dataset, value, message):
    entry = set_file(dataset, value)
    (dataset.parent / "x.h5").write_bytes(b"")
    with pytest.raises(DatasetError, match=message):
        shard_path(dataset, entry)
    with pytest.raises(DatasetError, match=message):
        MTGDataset(dataset, "all", verify=False, fields=False)


def test_an_absolute_path_into_the_folder_is_refused_too(dataset):
    entry = set_file(dataset, str((dataset / "worlds").resolve() / "campus-0000.h5"))
    with pytest.raises(DatasetError, match="must be relative"):
        verify_shard(dataset, entry)


def test_a_symlink_leading_out_or_to_a_device_is_refused(dataset, tmp_path):
    shard = dataset / "worlds" / "campus-0000.h5"
    outside = tmp_path / "elsewhere.h5"
    shutil.move(shard, outside)
    os.symlink(outside, shard)
    entry = set_file(dataset, "worlds/campus-0000.h5")
    with pytest.raises(DatasetError, match="leads out of the dataset folder"):
        verify_shard(dataset, entry)
    shard.unlink()
    os.symlink("/dev/zero", shard)
    with pytest.raises(DatasetError, match="leads out of the dataset folder"):
        verify_shard(dataset, entry)
    inner = dataset / "worlds" / "device"
    os.mkdir(inner)
    shard.unlink()
    os.symlink(inner, shard)  # inside the folder but not a regular file
    with pytest.raises(DatasetError, match="is not a regular file"):
        verify_shard(dataset, entry)


def test_a_symlink_to_a_shard_inside_the_folder_is_fine(dataset):
    shard = dataset / "worlds" / "campus-0000.h5"
    moved = dataset / "worlds" / "moved.h5"
    shutil.move(shard, moved)
    os.symlink("moved.h5", shard)
    entry = set_file(dataset, "worlds/campus-0000.h5")
    assert verify_shard(dataset, entry) == shard
    assert sha256_file(shard) == entry["sha256"]
