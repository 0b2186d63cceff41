"""A tiny MTG model overfits two synthetic frames: the whole loss trains the generator."""

import dataclasses

import torch

from mtgnav.models import compute_loss, make_model


def test_tiny_mtg_overfits_two_frames(tiny, sensor, task, grid, make_batch):
    torch.manual_seed(0)
    cfg, loss_cfg = tiny("mtg")
    model = make_model(cfg, sensor, task, grid)
    batch = make_batch(2)
    heading = torch.deg2rad(torch.tensor([-40.0, 10.0, 35.0]))[:, None, None]  # (G, 1, 1)
    steps = torch.cat([torch.cos(heading), torch.sin(heading)], -1).expand(3, 16, 2)
    batch["gt_paths"][1] = torch.cumsum(steps, 1)  # frame 1: a different fan of three paths
    batch["gt_mask"][1, 2] = True

    hausdorff = dataclasses.replace(loss_cfg, reconstruction_mode="coverage")

    def coverage() -> float:  # trained by the default ADE, measured by average Hausdorff
        return compute_loss(model.generate(batch), batch, hausdorff, grid)[1]["reconstruction"]

    start = coverage()
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(100):
        opt.zero_grad()
        total, logs = compute_loss(model(batch), batch, loss_cfg, grid)
        total.backward()
        opt.step()
    end = coverage()
    assert end < 0.25 * start, (start, end)
    assert end < 0.6  # [m] mean average-Hausdorff distance of each gt to its nearest path
