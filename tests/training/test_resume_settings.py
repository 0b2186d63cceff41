"""A resumed run applies a changed learning rate and weight decay to the restored optimiser."""

import torch
from synthetic_training import datasets, tiny_config

from mtgnav.training.checkpoint import load_optimizer
from mtgnav.training.loop import train


def test_resume_applies_the_new_lr_and_weight_decay(tmp_path):
    out = tmp_path / "run"
    train(
        tiny_config(out, max_steps=2, weight_decay=0.0, lr_schedule="constant"), datasets=datasets()
    )
    more = tiny_config(out, max_steps=4, lr=0.01, weight_decay=0.3, lr_schedule="constant")
    result = train(more, resume=True, datasets=datasets())
    assert result.step == 4
    probe = torch.optim.AdamW(result.model.parameters(), lr=1.0, weight_decay=0.0)
    load_optimizer(probe, result.model, out / "checkpoints" / "last")
    assert {g["lr"] for g in probe.param_groups} == {0.01}
    assert {g["weight_decay"] for g in probe.param_groups} == {0.3}


def test_a_run_ends_with_a_summary_line(tmp_path):
    result = train(tiny_config(tmp_path / "run", max_steps=1), datasets=datasets())
    line = result.summary()
    assert "\n" not in line and "1 steps" in line and "best:" in line and "TrainResult" not in line


def test_the_cosine_schedule_decays_the_rate_to_lr_min_at_the_last_step(tmp_path):
    cfg = tiny_config(tmp_path / "run", max_steps=5, lr=0.01, lr_min=1e-4)
    rates = [cfg.lr_at(s, 5) for s in range(5)]
    assert rates[0] == 0.01 and abs(rates[-1] - 1e-4) < 1e-12
    assert all(a > b for a, b in zip(rates, rates[1:], strict=False))
    assert abs(rates[2] - (1e-4 + 0.01) / 2) < 1e-12  # half way: the mean of the two
    result = train(cfg, datasets=datasets())
    probe = torch.optim.AdamW(result.model.parameters(), lr=1.0)
    load_optimizer(probe, result.model, tmp_path / "run" / "checkpoints" / "last")
    assert {g["lr"] for g in probe.param_groups} == {rates[-1]}
