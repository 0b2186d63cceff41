"""The on-disk format: shards round-trip, splits are disjoint by world, bad folders are named."""

import json

import h5py
import numpy as np
import pytest

from mtgnav.data.format import (
    RANGE_UNIT,
    DatasetError,
    WorldRecord,
    finished_shard,
    read_manifest,
    read_shard,
    split_worlds,
    verify_shard,
    write_shard,
)
from mtgnav.world import SemanticMap


def make_record(name="w0", n=4, seed=1) -> WorldRecord:
    rng = np.random.default_rng(seed)
    world = SemanticMap(rng.integers(0, 9, (30, 40)).astype(np.uint8), 0.1, (-1.0, 2.0), name)
    s = n + 2
    counts = rng.integers(1, 4, n)
    return WorldRecord(
        name=name,
        seed=seed,
        world=world,
        scan_ranges=rng.uniform(0, 100, (s, 16, 50)).astype(np.float32),
        scan_intensity=rng.integers(0, 255, (s, 16, 50)).astype(np.uint8),
        scan_stamp=np.arange(s) / 3.0,
        scan_pose=rng.normal(size=(s, 3)),
        odom_stamp=np.arange(40) / 10.0,
        odom=rng.normal(size=(40, 2)).astype(np.float32),
        sample_scans=np.stack([np.arange(n), np.arange(n) + 1, np.arange(n) + 2], 1),
        sample_odom=np.arange(10)[None] + np.arange(n)[:, None] * 3,
        sample_pose=rng.normal(size=(n, 3)),
        gt_offsets=np.concatenate([[0], np.cumsum(counts)]),
        gt_paths=rng.normal(size=(counts.sum(), 16, 2)).astype(np.float32),
        sample_occlusion=rng.uniform(size=n).astype(np.float32),
        sample_people=rng.integers(0, 3, n).astype(np.int32),
        stats={"unreachable_frames": 0},
    )


def test_shard_round_trip_keeps_everything_within_quantisation(tmp_path):
    rec = make_record()
    path = tmp_path / "worlds" / "w0.h5"
    entry = write_shard(rec, path, "abc")
    shard = read_shard(path)
    assert entry["n_samples"] == 4 and entry["n_scans"] == 6
    np.testing.assert_array_equal(shard.world.classes, rec.world.classes)
    assert shard.world.origin == rec.world.origin and shard.world.resolution == 0.1
    ranges = shard.ranges(np.arange(6))
    assert np.abs(ranges - rec.scan_ranges).max() <= RANGE_UNIT / 2 + 1e-5
    np.testing.assert_array_equal(shard.scan_intensity, rec.scan_intensity)
    for i in range(4):
        want = rec.gt_paths[rec.gt_offsets[i] : rec.gt_offsets[i + 1]]
        np.testing.assert_array_equal(shard.gt(i), want)
    np.testing.assert_array_equal(shard.sample_odom, rec.sample_odom)


def test_finished_shard_requires_matching_sidecar(tmp_path):
    path = tmp_path / "worlds" / "w0.h5"
    write_shard(make_record(), path, "abc")
    assert finished_shard(path, "abc") is not None
    assert finished_shard(path, "other-settings") is None
    with open(path, "r+b") as f:  # alter one byte: the shard must be rebuilt
        f.seek(-10, 2)
        f.write(b"\x00\x01")
    assert finished_shard(path, "abc") is None
    path.with_suffix(".json").unlink()
    assert finished_shard(path, "abc") is None


def test_failed_write_leaves_no_partial_shard(tmp_path):
    path = tmp_path / "worlds" / "w0.h5"
    rec = make_record()
    rec.gt_paths = object()  # fails half-way through the write, after the scans
    with pytest.raises(AttributeError):
        write_shard(rec, path, "abc")
    assert list(tmp_path.rglob("*")) in ([], [tmp_path / "worlds"])  # no shard, no temporary


def test_verify_shard_names_missing_and_altered_files(tmp_path):
    path = tmp_path / "worlds" / "w0.h5"
    entry = write_shard(make_record(), path, "abc")
    assert verify_shard(tmp_path, entry) == path
    with h5py.File(path, "a") as f:
        f.attrs["tampered"] = 1
    with pytest.raises(DatasetError, match="w0.h5.*checksum"):
        verify_shard(tmp_path, entry)
    path.unlink()
    with pytest.raises(DatasetError, match="w0.h5.*missing"):
        verify_shard(tmp_path, entry)


def test_read_shard_rejects_foreign_file(tmp_path):
    path = tmp_path / "x.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(DatasetError, match="x.h5"):
        read_shard(path)
    bad = tmp_path / "garbage.h5"
    bad.write_bytes(b"not hdf5 at all")
    with pytest.raises(DatasetError, match="garbage.h5"):
        read_shard(bad)


def test_manifest_errors_name_the_problem(tmp_path):
    with pytest.raises(DatasetError, match="no manifest"):
        read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetError, match="not valid JSON"):
        read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "mtgnav-dataset", "version": 99}))
    with pytest.raises(DatasetError, match="version 99"):
        read_manifest(tmp_path)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 10, 37])
def test_splits_are_disjoint_by_world_and_cover_all(n):
    names = [f"w{i}" for i in range(n)]
    s = split_worlds(names, (0.8, 0.1, 0.1), seed=3)
    all_ = s["train"] + s["val"] + s["test"]
    assert sorted(all_) == sorted(names)
    assert len(set(all_)) == n
    if n >= 3:
        assert all(len(s[k]) >= 1 for k in ("train", "val", "test"))
    assert len(s["train"]) >= 1
    assert split_worlds(names, (0.8, 0.1, 0.1), seed=3) == s
