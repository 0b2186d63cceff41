"""Train-time sensor augmentation: each artefact changes what it should and nothing else."""

import dataclasses

import numpy as np
import pytest
import torch

from mtgnav.config import ConfigError, from_dict
from mtgnav.data.builder import build_dataset, synth_specs
from mtgnav.data.config import DatasetConfig, world_mount_height
from mtgnav.data.dataset import MTGDataset
from mtgnav.training.augment import MISSING_INTENSITY, AugmentConfig, augment_batch
from mtgnav.training.config import TrainConfig, train_config_from_data

B, S, R, W, V = 8, 3, 16, 90, 10
OFF = {f.name: 0.0 for f in dataclasses.fields(AugmentConfig) if f.name.startswith("p_")}


def only(name: str, **kw) -> AugmentConfig:
    return AugmentConfig(**(OFF | {f"p_{name}": 1.0} | kw))


def batch(seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    ranges = 2.0 + 20.0 * torch.rand((B, S, R, W), generator=g)
    ranges[torch.rand((B, S, R, W), generator=g) < 0.2] = 0.0  # no returns
    intensity = torch.rand((B, S, R, W), generator=g) * (ranges > 0)
    vel = torch.stack([1.5 * torch.rand((B, V), generator=g), torch.randn((B, V), generator=g)], -1)
    return {
        "ranges": ranges,
        "intensity": intensity,
        "velocities": vel,
        "index": torch.arange(B),
    }


def run(cfg: AugmentConfig, seed: int = 1, data=None):
    data = batch() if data is None else data
    out = augment_batch(data, cfg, torch.Generator().manual_seed(seed), deg_per_column=4.0)
    return data, out


def changed(a, b):
    return ~torch.isclose(a, b, rtol=0, atol=0)


@pytest.mark.parametrize("cfg", [AugmentConfig(enabled=False), AugmentConfig(**OFF)])
def test_disabled_or_zero_probabilities_is_the_identity(cfg):
    data, out = run(cfg)
    for k in data:
        assert torch.equal(data[k], out[k])


def test_defaults_keep_shapes_dtypes_and_are_finite_and_seeded():
    data, out = run(AugmentConfig())
    for k in ("ranges", "intensity", "velocities"):
        assert out[k].shape == data[k].shape and out[k].dtype == data[k].dtype
        assert torch.isfinite(out[k]).all()
    assert (out["ranges"] >= 0).all()
    assert (out["intensity"] >= 0).all() and (out["intensity"] <= 1).all()
    assert any(not torch.equal(data[k], out[k]) for k in ("ranges", "intensity", "velocities"))
    _, again = run(AugmentConfig())
    _, other = run(AugmentConfig(), seed=2)
    for k in out:
        assert torch.equal(out[k], again[k])
    assert not torch.equal(out["ranges"], other["ranges"])
    assert torch.equal(batch()["ranges"], data["ranges"])  # the input is left as it was


def test_empty_low_rings_blank_only_the_lowest_three_rings_alike_on_every_scan():
    data, out = run(only("low_rings"))
    diff = changed(data["ranges"], out["ranges"]) | changed(data["intensity"], out["intensity"])
    assert diff.any()
    assert not diff[:, :, 3:].any()
    assert (out["ranges"][diff] == 0).all() and (out["intensity"][diff] == 0).all()
    assert torch.equal(data["velocities"], out["velocities"])
    # the same (ring, column) cells on every scan of a sample: blanked anywhere, 0 everywhere
    hit = diff.any(1, keepdim=True).expand_as(diff)
    assert (out["ranges"][hit] == 0).all()
    sector = hit[:, 0, 0].sum(-1)  # (B,) columns blanked on ring 0
    assert (sector[sector > 0] >= 60 / 4 - 2).all()  # a sector of at least 60 degrees


def test_spurious_returns_lie_within_a_metre_in_a_narrow_sector():
    data, out = run(only("spurious"))
    diff = changed(data["ranges"], out["ranges"])
    assert diff.any()
    assert ((out["ranges"][diff] >= 0.3) & (out["ranges"][diff] <= 1.0)).all()
    cols = diff.any(1).any(1)  # (B, W)
    assert (cols.sum(-1) <= 6).all()
    assert torch.equal(diff[:, 0], diff[:, 1]) and torch.equal(diff[:, 0], diff[:, 2])
    assert torch.equal(data["velocities"], out["velocities"])


def test_columns_are_zeroed_or_copied_from_their_neighbour_per_scan():
    data, out = run(only("columns", column_share=0.2))
    diff = changed(data["ranges"], out["ranges"]).any(2)  # (B, S, W) columns changed
    assert diff.any()
    prev = torch.roll(data["ranges"], 1, dims=-1)
    b, s, w = torch.nonzero(diff, as_tuple=True)
    col = out["ranges"][b, s, :, w]
    assert ((col == 0).all(-1) | (col == prev[b, s, :, w]).all(-1)).all()
    assert not torch.equal(diff[:, 0], diff[:, 1])  # drawn per scan
    assert torch.equal(data["velocities"], out["velocities"])


def test_intensity_scale_and_absence_touch_intensity_only():
    data, out = run(only("intensity_scale"))
    assert torch.equal(data["ranges"], out["ranges"])
    ratio = out["intensity"] / data["intensity"].clamp(min=1e-6)
    unclipped = (out["intensity"] < 1) & (data["intensity"] > 0.01)
    assert ((ratio[unclipped] >= 0.5 - 1e-4) & (ratio[unclipped] <= 1.5 + 1e-4)).all()
    assert (out["intensity"] <= 1).all() and (out["intensity"][data["intensity"] == 0] == 0).all()
    data, out = run(only("intensity_absent"))
    assert torch.equal(data["ranges"], out["ranges"])
    expect = torch.where(data["ranges"] > 0, MISSING_INTENSITY, 0.0)
    assert torch.allclose(out["intensity"], expect)


def test_odometry_gets_a_bias_and_noise_and_nothing_else_changes():
    data, out = run(only("odometry"))
    assert torch.equal(data["ranges"], out["ranges"])
    assert torch.equal(data["intensity"], out["intensity"])
    delta = out["velocities"] - data["velocities"]
    assert (delta.abs() > 0).all() and delta.abs().max() < 0.5


def test_config_is_checked_and_loads_through_train_config():
    with pytest.raises(ConfigError, match="p_spurious"):
        AugmentConfig(p_spurious=1.5)
    cfg = train_config_from_data({"data": "x"}, ["augment.enabled=false", "augment.p_odometry=0"])
    assert cfg.augment.enabled is False and cfg.augment.p_odometry == 0
    assert train_config_from_data({}).augment == AugmentConfig()
    old = {k: v for k, v in dataclasses.asdict(TrainConfig()).items() if k != "augment"}
    assert from_dict(TrainConfig, old).augment == AugmentConfig()  # configs saved before it


def test_mount_height_range_is_checked():
    with pytest.raises(ConfigError, match="mount_height_range"):
        DatasetConfig(mount_height_range=(1.0, 0.5))
    with pytest.raises(ConfigError, match="mount_height_range"):
        DatasetConfig(mount_height_range=(0.0, 0.5))
    assert world_mount_height(DatasetConfig(mount_height_range=None), 3) == 0.6


def test_worlds_get_their_own_mount_height_stored_per_sample(tiny_config, tmp_path):
    cfg = tiny_config(seed=6, frames_per_world=2, mount_height_range=(0.4, 1.0))
    man = build_dataset(cfg, synth_specs(2, 6), tmp_path / "ds", workers=1, progress=False)
    assert man["sensor"]["mount_height"] == cfg.sensor.mount_height  # nominal in the manifest
    ds = MTGDataset(tmp_path / "ds", "all", fields=False)
    heights = []
    for shard in ds.shards:
        assert shard.sample_mount_height is not None and len(shard.sample_mount_height)
        assert np.ptp(shard.sample_mount_height) == 0
        heights.append(float(shard.sample_mount_height[0]))
    assert all(0.4 <= h <= 1.0 for h in heights) and heights[0] != heights[1]
    assert ds.mount_height(0) == pytest.approx(heights[0])
