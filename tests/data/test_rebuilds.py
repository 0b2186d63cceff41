"""Resumed and re-run builds give the manifest of an uninterrupted build, and the dataset id
comes from the content, not from the HDF5 file bytes."""

import copy
import json
import shutil

import pytest

from mtgnav.config import ConfigError
from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.config import DatasetConfig, fit_to_map
from mtgnav.data.format import DatasetError, check_manifest, manifest_id, read_manifest


def _manifest(root):
    return json.loads((root / "manifest.json").read_text())


def test_a_resumed_or_rerun_build_writes_the_same_manifest(tiny_dataset, tmp_path, tiny_config):
    whole = _manifest(tiny_dataset)
    ds = tmp_path / "ds"
    shutil.copytree(tiny_dataset, ds)
    (ds / "manifest.json").unlink()  # killed before the manifest: two shards survive
    (ds / "worlds" / "campus-0001.h5").unlink()
    resumed = build_dataset(tiny_config(seed=6), synth_specs(3, 6), ds, 1, None, False)
    assert resumed == whole
    assert all(w["source"] == "procedural" for w in resumed["worlds"])
    rerun = build_dataset(tiny_config(seed=6), synth_specs(3, 6), ds, 1, None, False)
    assert rerun == whole


def test_the_dataset_id_follows_content_not_file_bytes(tiny_dataset):
    man = read_manifest(tiny_dataset)
    assert all(len(w["content_sha256"]) == 64 for w in man["worlds"])
    other_bytes = copy.deepcopy(man)
    for w in other_bytes["worlds"]:
        w["sha256"] = "0" * 64  # another HDF5 build writes other bytes for the same arrays
    assert manifest_id(other_bytes) == manifest_id(man) == man["id"]
    other_content = copy.deepcopy(man)
    other_content["worlds"][0]["content_sha256"] = "1" * 64
    assert manifest_id(other_content) != manifest_id(man)


def test_manifest_check_names_the_missing_key(tiny_dataset):
    man = read_manifest(tiny_dataset)
    broken = {**man, "splits": {**man["splits"], "test": ["nowhere"]}}
    with pytest.raises(DatasetError, match=r"splits.test names worlds \['nowhere'\]"):
        check_manifest(broken, "m.json")
    del broken["counts"]
    with pytest.raises(DatasetError, match="m.json: missing key 'counts'"):
        check_manifest(broken, "m.json")


def test_zero_worlds_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="--worlds 0"):
        synth_specs(0, 0)
    with pytest.raises(ConfigError, match="no worlds"):
        build_dataset(DatasetConfig(), [], tmp_path / "ds")
    assert not (tmp_path / "ds").exists()


@pytest.mark.parametrize(("res", "want"), [(0.1, 0.2), (0.05, 0.2), (0.5, 0.5), (0.15, 0.15)])
def test_planning_resolutions_become_multiples_of_the_map_resolution(res, want):
    cfg = fit_to_map(DatasetConfig(), res)
    for section in (cfg.groundtruth, cfg.robot):
        assert section.planning_resolution == pytest.approx(want)
        factor = section.planning_resolution / res
        assert abs(factor - round(factor)) < 1e-9
