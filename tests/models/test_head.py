"""The traversability head: every preset has one on the training grid pooled by its stride,
a config without it (the checkpoints shipped before it) has no head and no output, its loss is
a cross-entropy plus an L1 on the pooled signed distance and it learns; and per-scan intensity
normalisation cancels a lidar's global reflectivity scale."""

import pytest
import torch

from mtgnav.config import ConfigError, from_dict, to_dict
from mtgnav.models import compute_loss, make_model
from mtgnav.models.config import PRESETS, LossConfig, ModelConfig
from mtgnav.models.losses import head_loss, head_metrics, head_target
from mtgnav.models.model import head_grid, normalise_intensity
from mtgnav.world.localgrid import LocalGridConfig


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_predicts_the_pooled_local_grid(preset, tiny, sensor, task, grid, make_batch):
    cfg, _ = tiny(preset)
    model = make_model(cfg, sensor, task, grid)
    assert model.head_grid == LocalGridConfig(grid.x_range, grid.y_range, grid.resolution * 4)
    out = model(make_batch(3), sample=False)
    h, w = grid.shape
    assert out.traversability.shape == (3, 2, h // 4, w // 4)


def test_a_config_without_the_new_fields_has_no_head(tiny, sensor, task, grid, make_batch):
    cfg, _ = tiny("mtg")
    old = {k: v for k, v in to_dict(cfg).items() if k not in ("traversability_head",)}
    old.pop("intensity_norm")
    model = make_model(from_dict(ModelConfig, old), sensor, task, grid)
    assert model.head is None and model.head_grid is None
    assert not any(k.startswith("head.") for k in model.state_dict())
    out = model(make_batch(2), sample=False)
    assert out.traversability is None
    _, logs = compute_loss(out, make_batch(2), PRESETS["mtg"][1], grid)
    assert "head" not in logs


def test_the_grid_must_pool_by_the_stride():
    with pytest.raises(ConfigError, match="head_stride 3"):
        head_grid(LocalGridConfig((-2.0, 18.0), (-10.0, 10.0), 0.5), 3)


def test_the_target_is_the_mean_signed_distance_of_each_head_cell():
    sdf = torch.arange(16.0).reshape(1, 4, 4)
    want = torch.tensor([[[2.5, 4.5], [10.5, 12.5]]])
    torch.testing.assert_close(head_target(sdf, (2, 2)), want)
    with pytest.raises(ValueError, match="does not pool"):
        head_target(sdf, (3, 2))


def test_the_loss_is_cross_entropy_plus_l1_of_the_clipped_distance():
    sdf = torch.tensor([[[-4.0, 1.0], [0.5, 5.0]]])  # stride 1: the target is the field itself
    sure = torch.stack([torch.sign(sdf) * 50.0, sdf.clamp(-3, 3)], 1)  # right and confident
    assert float(head_loss(sure, sdf, 3.0)) < 1e-6
    wrong = sure.clone()
    wrong[:, 1] += 1.0  # 1 m off everywhere
    assert float(head_loss(wrong, sdf, 3.0)) == pytest.approx(1.0, abs=1e-6)
    unsure = torch.stack([torch.zeros_like(sdf), sdf.clamp(-3, 3)], 1)
    assert float(head_loss(unsure, sdf, 3.0)) == pytest.approx(float(torch.log(torch.tensor(2.0))))


def test_the_head_learns_a_batch(tiny, sensor, task, grid, make_batch):
    torch.manual_seed(0)
    cfg, _ = tiny("mtg")
    model = make_model(cfg, sensor, task, grid)
    batch = make_batch(4, seed=1)
    y = grid.frame.centres()[..., 1]
    batch["dist_field"] = torch.from_numpy(1.5 - abs(y)).float().expand(4, *grid.shape)
    only_head = LossConfig(kl=0, reconstruction=0, final=0, diversity=0, traversability=0)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    for _ in range(150):
        total, logs = compute_loss(model(batch), batch, only_head, grid)
        first = first if first is not None else logs["head"]
        opt.zero_grad()
        total.backward()
        opt.step()
    assert logs["head"] < 0.3 * first
    pred = model(batch, sample=False).traversability
    counts = head_metrics(pred, batch["dist_field"], model.head_grid)
    assert float(counts["head_intersection"] / counts["head_union"]) > 0.8


def test_per_scan_normalisation_cancels_a_global_intensity_scale():
    gen = torch.Generator().manual_seed(0)
    ranges = torch.rand(2, 3, 4, 20, generator=gen) * 10
    ranges[ranges < 2] = 0.0  # some beams without return
    intensity = torch.where(ranges > 0, 0.05 + 0.2 * torch.rand(2, 3, 4, 20, generator=gen), 0.0)
    a = normalise_intensity(ranges, intensity)
    torch.testing.assert_close(normalise_intensity(ranges, 0.5 * intensity), a)
    assert torch.all(a[ranges == 0] == 0) and float(a.max()) <= 1.0
    # each scan's returns average 1/4 (no value clipped here)
    mean = (a * (ranges > 0)).sum((-2, -1)) / (ranges > 0).sum((-2, -1))
    torch.testing.assert_close(mean, torch.full_like(mean, 0.25))
    # a constant intensity (a lidar without one) becomes 1/4 on every return
    const = normalise_intensity(ranges, torch.where(ranges > 0, 0.3, 0.0))
    assert torch.allclose(const[ranges > 0], torch.tensor(0.25))
