"""Building datasets: deterministic, resumable, split by world, and clear about bad folders."""

import json
import shutil

import numpy as np
import pytest
import torch

from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.dataset import MTGDataset, collate
from mtgnav.data.format import DatasetError, read_manifest
from mtgnav.data.show import show_sample
from mtgnav.data.stats import dataset_stats, format_stats


def test_manifest_lists_worlds_splits_counts_and_checksums(tiny_dataset):
    man = read_manifest(tiny_dataset)
    assert man["format"] == "mtgnav-dataset" and man["version"] == 1
    names = [w["name"] for w in man["worlds"]]
    assert len(names) == 3
    splits = man["splits"]
    assert sorted(splits["train"] + splits["val"] + splits["test"]) == sorted(names)
    assert all(len(splits[k]) == 1 for k in ("train", "val", "test"))
    assert man["counts"]["samples"] == sum(w["n_samples"] for w in man["worlds"]) > 0
    assert all(len(w["sha256"]) == 64 for w in man["worlds"])
    assert not list(tiny_dataset.rglob(".tmp-*"))


def test_items_and_batches_have_the_documented_shapes(tiny_dataset):
    ds = MTGDataset(tiny_dataset, "all")
    item = ds[0]
    r, w = ds.lidar_geometry.shape
    assert item["ranges"].shape == (3, r, w) and item["intensity"].shape == (3, r, w)
    assert item["velocities"].shape == (10, 2)
    g = item["gt_paths"]
    assert g.ndim == 3 and g.shape[1:] == (16, 2) and len(g) >= 1
    assert item["dist_field"].shape == ds.grid.shape
    assert np.all(np.isfinite(item["ranges"])) and item["ranges"].max() <= 100.0
    batch = collate([ds[i] for i in range(min(4, len(ds)))])
    assert batch["gt_paths"].shape[0] == batch["gt_mask"].shape[0] == len(batch["index"])
    assert batch["gt_mask"].any(dim=1).all()
    assert batch["ranges"].dtype == torch.float32


def test_signed_distance_is_negative_under_non_traversable_ground(tiny_dataset):
    ds = MTGDataset(tiny_dataset, "all")
    item = ds[0]
    sdf = item["dist_field"]
    assert (sdf < 0).any() and (sdf > 0).any()
    # the robot stands on traversable ground: the cell under it has positive clearance
    g = ds.grid
    i, j = g.frame.world_to_cell(np.zeros(2))
    assert sdf[i, j] > 0


def test_observation_velocities_are_the_ten_readings_before_the_newest_scan(tiny_dataset):
    ds = MTGDataset(tiny_dataset, "all")
    w, i = ds.locate(3)
    shard = ds.shards[w]
    stamps = shard.odom_stamp[shard.sample_odom[i]]
    scan_t = shard.scan_stamp[shard.sample_scans[i]]
    assert np.all(np.diff(stamps) > 0) and np.all(np.diff(scan_t) > 0)
    assert stamps[-1] <= scan_t[-1] < stamps[-1] + 0.1 + 1e-9


def test_same_seed_same_bytes_whatever_the_worker_count(tiny_config, tmp_path, tiny_dataset):
    out = tmp_path / "again"
    build_dataset(tiny_config(seed=6), synth_specs(3, 6), out, workers=2, progress=False)
    a, b = read_manifest(tiny_dataset), read_manifest(out)
    assert [w["sha256"] for w in a["worlds"]] == [w["sha256"] for w in b["worlds"]]
    assert a["id"] == b["id"]


def test_resume_rebuilds_only_what_is_missing_and_refuses_other_settings(tiny_config, tmp_path):
    out = tmp_path / "ds"
    cfg = tiny_config(seed=2, frames_per_world=3)
    build_dataset(cfg, synth_specs(2, 2), out, workers=1, progress=False)
    first = read_manifest(out)
    victim = out / first["worlds"][0]["file"]
    victim.unlink()  # as if the build had been killed while writing this world
    kept = out / first["worlds"][1]["file"]
    mtime = kept.stat().st_mtime_ns
    build_dataset(cfg, synth_specs(2, 2), out, workers=1, progress=False)
    assert read_manifest(out)["id"] == first["id"]
    assert kept.stat().st_mtime_ns == mtime  # finished shard untouched
    with pytest.raises(DatasetError, match="other settings"):
        build_dataset(
            tiny_config(seed=3, frames_per_world=3), synth_specs(2, 3), out, 1, None, False
        )
    assert read_manifest(out)["id"] == first["id"]  # nothing overwritten


def test_altered_shard_is_refused_by_the_dataset(tmp_path, tiny_dataset):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    man = json.loads((copy / "manifest.json").read_text())
    with open(copy / man["worlds"][0]["file"], "r+b") as f:
        f.seek(100)
        f.write(b"\xff\xff\xff")
    with pytest.raises(DatasetError, match="checksum"):
        MTGDataset(copy, "all")
    man["version"] = 7
    (copy / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(DatasetError, match="version 7"):
        MTGDataset(copy, "all")


def test_unknown_split_is_named(tiny_dataset):
    with pytest.raises(DatasetError, match="unknown split 'tset'"):
        MTGDataset(tiny_dataset, "tset")


def test_show_and_stats(tmp_path, tiny_dataset):
    png = tmp_path / "s.png"
    show_sample(tiny_dataset, 2, png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    st = dataset_stats(tiny_dataset)
    assert sum(s["samples"] for s in st["splits"].values()) == st["samples"]
    assert "paths/sample" in format_stats(st)


def test_stats_report_what_the_view_rule_changed(tiny_dataset):
    st = dataset_stats(tiny_dataset)
    v = st["view_rule"]
    assert 0 <= v["share_of_paths"] <= 1 and 0 <= v["share_of_frames"] <= 1
    assert v["emptied_frames"] <= v["changed_frames"] + st["unreachable_frames_excluded"]
    assert "view rule:" in format_stats(st)
