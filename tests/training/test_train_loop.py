import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml
from synthetic_training import GRID, TINY_MODEL, SyntheticDataset, datasets, tiny_config

import mtgnav.training.loop as loop
from mtgnav.config import ConfigError
from mtgnav.training.checkpoint import CheckpointError, load_checkpoint, read_meta
from mtgnav.training.loop import TrainingDiverged, train, train_from_args, trajectory_metrics

HERE = Path(__file__).parent


class Killed(Exception):
    pass


def kill_at(step):
    def on_step(s, model):
        if s == step:
            raise Killed(f"killed after step {s}")

    return on_step


def weights(path):
    return load_checkpoint(path)[0].state_dict()


def assert_same_weights(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


def rows(run):
    with open(Path(run) / "metrics.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "minutes"} for r in csv.DictReader(f)]


def average_hausdorff(a, b):
    """Eq. hausdorff by its definition, pair by pair."""
    ab = sum(min(float((p - q).norm()) for q in b) for p in a) / len(a)
    ba = sum(min(float((p - q).norm()) for q in a) for p in b) / len(b)
    return 0.5 * (ab + ba)


def test_trajectory_metrics_on_a_known_case():
    t = torch.arange(1, 17, dtype=torch.float32)
    straight = torch.stack([t, torch.zeros_like(t)], -1)  # (16, 2) along x
    left = torch.stack([torch.zeros_like(t), t], -1)  # along y
    shifted = straight + torch.tensor([0.0, 1.0])
    traj = torch.stack([straight, shifted])[None]  # (1, 2, 16, 2)
    gt = torch.stack([straight, left])[None]  # (1, 2, 16, 2)
    field = torch.ones(1, *GRID.shape)
    field[0, :, 18] = -1.0  # the cells with y in [0, 1)
    m = trajectory_metrics(traj, gt, torch.tensor([[True, False]]), field, GRID)
    assert m["coverage"].item() == pytest.approx(1.0)
    assert m["n_gt_frames"].item() == 1
    # Share of path length from the robot: `straight` lies on y = 0 all its 16 m; `shifted`
    # only on its first segment, (0, 0) -> (1, 1), before it runs along y = 1.
    diag = math.sqrt(2.0)
    rate = (1.0 + diag / (diag + 15.0)) / 2
    assert m["nontraversable"].item() == pytest.approx(rate, rel=1e-5)
    m = trajectory_metrics(traj, gt, torch.tensor([[True, True]]), field, GRID)
    nearest = min(average_hausdorff(straight, left), average_hausdorff(shifted, left))
    assert m["coverage"].item() == pytest.approx((1.0 + math.exp(-nearest)) / 2, rel=1e-5)
    far = traj + torch.tensor([10.0, 0.0])  # x up to 26 m: beyond the grid's 18 m
    m = trajectory_metrics(far, gt, torch.tensor([[True, True]]), field, GRID)
    first = math.sqrt(122.0)  # (0, 0) -> (11, 1), then 15 m along y = 1, 8 m of it past x = 18
    rate = (1.0 + (first + 8.0) / (first + 15.0)) / 2
    assert m["nontraversable"].item() == pytest.approx(rate, rel=1e-5)


def test_validation_coverage_is_a_mean_over_frames_not_over_paths():
    t = torch.arange(1, 17, dtype=torch.float32)
    straight = torch.stack([t, torch.zeros_like(t)], -1)
    far_left = straight + torch.tensor([0.0, 100.0])  # exp(-100): never covered
    traj = torch.stack([straight, straight])[:, None]  # (2, 1, 16, 2)
    gt = torch.stack(
        [torch.stack([straight, straight, straight]), torch.stack([far_left] * 3)]
    )  # (2, 3, 16, 2)
    mask = torch.tensor([[True, False, False], [True, True, True]])
    field = torch.ones(2, *GRID.shape)
    m = trajectory_metrics(traj, gt, mask, field, GRID)
    # Frame 0 covers its one path (1.0), frame 1 none of its three (0.0): 0.5 per frame where
    # pooling over the four paths would give 0.25.
    assert m["coverage"].item() / m["n_gt_frames"].item() == pytest.approx(0.5)
    mask[0] = False  # a frame without ground truth counts for neither sum
    m = trajectory_metrics(traj, gt, mask, field, GRID)
    assert (m["coverage"].item(), m["n_gt_frames"].item()) == (pytest.approx(0.0), 1)


def test_run_writes_logs_checkpoints_and_best(straight_run):
    r = straight_run
    assert (r.step, r.epoch, r.stopped) == (9, 3, "epochs")
    log = rows(r.out)
    train_rows = [x for x in log if x["train/total"]]
    val_rows = [x for x in log if x["val/total"]]
    assert [int(x["step"]) for x in train_rows] == [3, 6, 9]
    assert [int(x["step"]) for x in val_rows] == [3, 6, 9]
    assert [float(x["epoch"]) for x in val_rows] == [1, 2, 3]
    coverages = [float(x["val/coverage"]) for x in val_rows]
    best = read_meta(r.best)
    assert best.metrics["coverage"] == pytest.approx(max(coverages), rel=1e-5)
    assert r.best_coverage == best.metrics["coverage"]
    last = read_meta(r.last)
    assert (last.step, last.epoch, last.state["batch_in_epoch"]) == (9, 3, 0)
    assert last.has_optimizer and not best.has_optimizer
    assert 0 <= r.metrics["nontraversable"] <= 1
    assert (r.out / "config.yaml").is_file()
    assert_same_weights(weights(r.last), r.model.state_dict())


def test_resume_after_a_kill_mid_epoch_matches_the_straight_run(tmp_path, straight_run):
    cfg = tiny_config(tmp_path / "run", checkpoint_every=2, log_every=3)
    with pytest.raises(Killed):
        train(cfg, datasets=datasets(), on_step=kill_at(6))
    meta = read_meta(tmp_path / "run" / "checkpoints" / "last")
    assert (meta.step, meta.epoch, meta.state["batch_in_epoch"]) == (4, 1, 1)
    assert meta.state["log_pending_steps"] == 1  # step 4 awaits the row of step 6
    assert rows(tmp_path / "run")[-1]["step"] == "6"  # logged after the checkpoint: replayed
    result = train(cfg, resume=True, datasets=datasets())
    assert (result.step, result.stopped) == (9, "epochs")
    assert_same_weights(weights(result.last), weights(straight_run.last))
    assert rows(result.out) == rows(straight_run.out)


def test_resume_after_sigkill_of_a_training_process(tmp_path, straight_run):
    # The child uses this process's intra-op thread count (numba's OpenMP layer may have raised
    # it), and the comparison allows float rounding: the two processes only share the code.
    run = tmp_path / "run"
    script = (
        "import time, torch\n"
        "from synthetic_training import datasets, tiny_config\n"
        "from mtgnav.training.loop import train\n"
        f"torch.set_num_threads({torch.get_num_threads()})\n"
        f"cfg = tiny_config({str(run)!r}, checkpoint_every=1)\n"
        "train(cfg, datasets=datasets(), on_step=lambda s, m: time.sleep(0.3))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(HERE)}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, stderr=subprocess.PIPE)
    meta_path = run / "checkpoints" / "last" / "checkpoint.json"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if meta_path.exists() and json.loads(meta_path.read_text())["step"] >= 4:
                break
            time.sleep(0.02)
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    step = read_meta(run / "checkpoints" / "last").step
    assert 4 <= step < 9
    result = train(tiny_config(run, checkpoint_every=1), resume=True, datasets=datasets())
    assert result.step == 9
    resumed, straight = weights(result.last), weights(straight_run.last)
    assert resumed.keys() == straight.keys()
    for k in straight:
        assert torch.allclose(resumed[k], straight[k], rtol=1e-5, atol=1e-6), k


def test_max_steps_stops_mid_epoch_and_a_resume_continues(tmp_path, straight_constant_run):
    cfg = tiny_config(tmp_path / "run", max_steps=4, lr_schedule="constant")
    first = train(cfg, datasets=datasets())
    assert (first.step, first.stopped) == (4, "max_steps")
    assert read_meta(first.last).state["batch_in_epoch"] == 1
    assert first.metrics  # validated before stopping
    more = tiny_config(tmp_path / "run", max_steps=None, lr_schedule="constant")
    result = train(more, resume=True, datasets=datasets())
    assert (result.step, result.stopped) == (9, "epochs")
    assert_same_weights(weights(result.last), weights(straight_constant_run.last))


def test_time_budget_stops_the_run(tmp_path):
    result = train(tiny_config(tmp_path / "run", max_minutes=1e-9), datasets=datasets())
    assert (result.step, result.stopped) == (1, "max_minutes")
    assert read_meta(result.last).state["minutes"] > 0


def test_nan_stops_with_the_step_and_keeps_the_last_good_checkpoint(tmp_path):
    def poison(step, model):
        if step == 4:
            with torch.no_grad():
                next(model.parameters()).fill_(float("nan"))

    cfg = tiny_config(tmp_path / "run", checkpoint_every=2)
    with pytest.raises(TrainingDiverged) as e:
        train(cfg, datasets=datasets(), on_step=poison)
    msg = str(e.value)
    assert "step 5" in msg and "nan" in msg and "(step 4) is the last good checkpoint" in msg
    model, _, meta = load_checkpoint(tmp_path / "run" / "checkpoints" / "last")
    assert meta.step == 4
    assert all(torch.isfinite(p).all() for p in model.parameters())


def test_exploding_loss_stops_before_any_checkpoint(tmp_path):
    cfg = tiny_config(tmp_path / "run", explode_threshold=1e-3)
    with pytest.raises(TrainingDiverged, match=r"step 1 .*explode_threshold 0\.001.*no checkpoint"):
        train(cfg, datasets=datasets())
    assert not (tmp_path / "run" / "checkpoints" / "last").exists()


def test_a_fresh_run_refuses_an_existing_run_folder(straight_run):
    with pytest.raises(ConfigError, match="already holds a run"):
        train(tiny_config(straight_run.out), datasets=datasets())


def test_resume_refuses_another_model_or_dataset(straight_run):
    with pytest.raises(CheckpointError, match=r"model\.gru_hidden: 16 -> 24"):
        train(
            tiny_config(straight_run.out, model={"gru_hidden": 24}),
            resume=True,
            datasets=datasets(),
        )
    other = (SyntheticDataset(12, seed=1, manifest_id="another"), SyntheticDataset(5, seed=2))
    with pytest.raises(CheckpointError, match="another"):
        train(tiny_config(straight_run.out), resume=True, datasets=other)


def test_resume_without_a_checkpoint_is_an_error(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        train(tiny_config(tmp_path / "run"), resume=True, datasets=datasets())


def test_fine_tuning_starts_from_the_given_weights(tmp_path, straight_run):
    cfg = tiny_config(tmp_path / "run", init_from=str(straight_run.best), max_steps=1, lr=1e-9)
    result = train(cfg, datasets=datasets())
    start = weights(straight_run.best)
    for k, v in result.model.state_dict().items():
        assert torch.allclose(v, start[k], atol=1e-6), k


def test_train_from_args_reads_yaml_overrides_and_resumes(
    tmp_path, monkeypatch, straight_constant_run
):
    monkeypatch.setattr(loop, "_open_datasets", lambda cfg: datasets())
    run = str(tmp_path / "run")
    path = tmp_path / "train.yaml"
    settings = {"out": run, "device": "cpu", "progress": False, "tensorboard": False}
    path.write_text(yaml.safe_dump({**settings, "lr": 0.001, "epochs": 3, "model": TINY_MODEL}))
    overrides = ["batch_size=4", "max_steps=4", "lr_schedule=constant"]
    first = train_from_args(str(path), "mtg", overrides, resume=False)
    assert (first.step, first.stopped) == (4, "max_steps")
    result = train_from_args(None, None, [f"out={run}", "max_steps=null"], resume=True)
    assert (result.step, result.stopped) == (9, "epochs")
    assert_same_weights(weights(result.last), weights(straight_constant_run.last))
