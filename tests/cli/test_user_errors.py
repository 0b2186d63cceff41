"""Every user error ends in one line ``mtgnav: error: ...`` naming the file or value, exit status
2, and nothing half-written (issue 7, section 3)."""

from __future__ import annotations

import errno
import json
import logging
import shutil
from pathlib import Path

import numpy as np
import pytest
from cli_output import error_line

from mtgnav.cli import main
from mtgnav.config import save_yaml, to_dict
from mtgnav.data.builder import _build_one, build_dataset, synth_specs
from mtgnav.data.format import DatasetError
from mtgnav.models.config import tiny_sizes
from mtgnav.training.config import config_for_variant
from mtgnav.world import Cls, SemanticMap
from mtgnav.world.io import save_semantic_map


def mtgnav(argv: list) -> int:
    return main([str(a) for a in argv])


def fails(argv: list, capsys, *expected: str) -> str:
    """Run ``mtgnav argv``: exit status 2 and one error line holding every expected piece."""
    assert mtgnav(argv) == 2
    line = error_line(capsys)
    for piece in expected:
        assert piece in line, line
    return line


@pytest.fixture(scope="module")
def two_worlds(tmp_path_factory, tiny_config):
    """A dataset of 2 worlds: a train split and neither val nor test."""
    out = tmp_path_factory.mktemp("two") / "ds"
    build_dataset(tiny_config(seed=2, frames_per_world=4), synth_specs(2, 2), out, 1, None, False)
    return out


@pytest.fixture
def copy_of(tmp_path):
    def copy(src: Path) -> Path:
        dst = tmp_path / f"copy-{src.name}"
        shutil.copytree(src, dst)
        return dst

    return copy


def train_yaml(path: Path, data: Path, out: Path, **over) -> Path:
    cfg = config_for_variant(
        "mtg",
        model=tiny_sizes(),
        data=str(data),
        out=str(out),
        batch_size=2,
        epochs=1,
        max_steps=over.pop("max_steps", 1),
        device="cpu",
        progress=False,
        tensorboard=False,
        **over,
    )
    save_yaml(cfg, path)
    return path


# ------------------------------------------------------------------------------ values


@pytest.mark.parametrize("size", ["0", "30"])
def test_world_generate_refuses_a_campus_under_40_m(tmp_path, capsys, size):
    out = tmp_path / "c.yaml"
    fails(["world", "generate", "--size", size, "--out", out], capsys, f"--size {size}", "40 m")
    assert not out.exists()


@pytest.mark.parametrize("index", ["9999", "-1"])
def test_data_show_names_the_index_and_the_valid_range(tiny_dataset, tmp_path, capsys, index):
    png = tmp_path / "s.png"
    argv = ["data", "show", tiny_dataset, "--index", index, "--out", png]
    fails(argv, capsys, f"--index {index}", "indices 0 to")
    assert not png.exists()


@pytest.mark.parametrize("worlds", ["0", "-2"])
def test_synth_refuses_no_worlds(tmp_path, capsys, worlds):
    out = tmp_path / "ds"
    fails(["data", "synth", "--out", out, "--worlds", worlds], capsys, f"--worlds {worlds}")
    assert not out.exists()


def test_build_refuses_no_areas_and_takes_resolution_with_a_yaml_map(tmp_path, capsys):
    path = tmp_path / "m.yaml"
    classes = np.full((100, 100), int(Cls.SIDEWALK), np.uint8)
    save_semantic_map(SemanticMap(classes, 0.1), path)
    out = tmp_path / "ds"
    # The README's form (--resolution with a YAML map) gets as far as the area count.
    argv = ["data", "build", "--map", path, "--resolution", "0.1", "--out", out, "--areas", "0"]
    fails(argv, capsys, "--areas 0")
    argv = ["data", "build", "--map", path, "--resolution", "0.5", "--out", out, "--areas", "2"]
    fails(argv, capsys, str(path), "resolution 0.1", "--resolution 0.5")
    assert not out.exists()


def test_eval_refuses_an_empty_split_and_zero_frames(two_worlds, tmp_path, capsys):
    out = tmp_path / "ev"
    base = ["eval", "--generator", "straight", "--data", two_worlds, "--out", out]
    fails([*base, "--split", "test"], capsys, "split 'test' has no samples", str(two_worlds))
    fails([*base, "--split", "train", "--max-frames", "0"], capsys, "--max-frames 0")
    assert not (out / "results.json").exists()


# ------------------------------------------------------------------------------ output paths


def test_an_out_that_is_a_file_or_lies_under_a_file_is_named(tiny_dataset, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    under = afile / "sub"
    ev = ["eval", "--generator", "straight", "--data", tiny_dataset, "--max-frames", "1"]
    fails([*ev, "--out", afile], capsys, str(afile), "is a file")
    fails([*ev, "--out", under], capsys, str(under))
    fails(["data", "synth", "--worlds", "1", "--out", afile], capsys, str(afile))
    fails(["data", "synth", "--worlds", "1", "--out", under], capsys, str(under))
    fails(["world", "generate", "--size", "40", "--out", under / "c.yaml"], capsys, str(under))
    assert afile.read_text() == "not a folder"


def test_eval_out_with_earlier_results_needs_overwrite_which_removes_stale_figures(
    tiny_dataset, tmp_path, capsys
):
    out = tmp_path / "ev"
    argv = ["eval", "--generator", "straight", "--data", tiny_dataset, "--split", "all"]
    argv += ["--out", str(out), "--max-frames", "2", "--figure-frames", "1"]
    assert mtgnav(argv) == 0
    before = (out / "results.json").read_bytes()
    (out / "stale-figure.png").write_bytes(b"old")
    fails(argv, capsys, str(out), "--overwrite")
    assert (out / "results.json").read_bytes() == before
    assert mtgnav([*argv, "--overwrite"]) == 0
    assert not (out / "stale-figure.png").exists()
    assert (out / "report.md").exists()


# ------------------------------------------------------------------------------ full disk


def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_disk_full_while_writing_a_shard_is_one_error_and_leaves_no_half_shard(
    tmp_path, monkeypatch, tiny_config
):
    """Inside the worker that builds a world (the build runs every world in a spawned process,
    so the failure is injected into the worker's body here; tests/cli/test_hostile_outputs.py
    fills a real disk under the whole command)."""
    import mtgnav.data.format as fmt

    monkeypatch.setattr(fmt, "_gz", _no_space)  # fails inside the HDF5 file, mid-shard
    out = tmp_path / "ds"
    (out / "worlds").mkdir(parents=True)
    job = (synth_specs(1, 0)[0], to_dict(tiny_config(frames_per_world=2)), str(out), "sid")
    with pytest.raises(DatasetError, match="No space left") as err:
        _build_one(job)
    assert "campus-0000" in str(err.value) and "\n" not in str(err.value)
    assert [p.name for p in (out / "worlds").iterdir()] == []  # no shard, sidecar or temp file


def test_disk_full_during_train_is_one_line_and_keeps_no_broken_checkpoint(
    tiny_dataset, tmp_path, capsys, monkeypatch
):
    import mtgnav.training.loop as loop

    def full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(loop, "save_checkpoint", full)
    run = tmp_path / "run"
    config = train_yaml(tmp_path / "t.yaml", tiny_dataset, run)
    fails(["train", "--config", config], capsys, "No space left", "checkpoints")
    assert not (run / "checkpoints" / "last").exists()


# ------------------------------------------------------------------------------ damaged manifest


DAMAGES = {
    "missing keys": lambda man: json.dumps({k: man[k] for k in ("format", "version")}).encode(),
    "a JSON list": lambda man: b"[1, 2, 3]",
    "non-UTF-8 bytes": lambda man: b'{"format": "mtgnav-dataset", "x": "\xff\xfe"}',
    "a world without name": lambda man: json.dumps(
        {**man, "worlds": [{k: v for k, v in w.items() if k != "name"} for w in man["worlds"]]}
    ).encode(),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_every_command_reading_a_damaged_manifest_names_it(
    tiny_dataset, copy_of, tmp_path, capsys, damage
):
    ds = copy_of(tiny_dataset)
    manifest = ds / "manifest.json"
    manifest.write_bytes(DAMAGES[damage](json.loads(manifest.read_text())))
    commands = [
        ["data", "stats", ds],
        ["data", "show", ds, "--out", tmp_path / "s.png"],
        ["eval", "--generator", "straight", "--data", ds, "--out", tmp_path / "ev"],
        ["train", "--config", train_yaml(tmp_path / "t.yaml", ds, tmp_path / "run")],
        ["data", "synth", "--worlds", "3", "--out", ds],
    ]
    for argv in commands:
        fails(argv, capsys, str(manifest))


# ------------------------------------------------------------------------------ splits, reruns


def test_two_worlds_warn_of_the_missing_splits_and_training_says_there_is_no_best(
    two_worlds, tmp_path, capsys, caplog, tiny_config
):
    with caplog.at_level(logging.WARNING, logger="mtgnav"):
        out = tmp_path / "again"
        build_dataset(tiny_config(seed=2, frames_per_world=4), synth_specs(2, 2), out, 1)
    assert "no val and no test split" in caplog.text
    run = tmp_path / "run"
    assert mtgnav(["train", "--config", train_yaml(tmp_path / "t.yaml", two_worlds, run)]) == 0
    captured = capsys.readouterr()
    assert "no val split" in captured.err
    assert "no best checkpoint" in captured.out and "best=None" not in captured.out
    assert (run / "checkpoints" / "last").exists()


def test_rerunning_synth_with_other_settings_or_worlds_refuses_and_changes_nothing(
    tiny_dataset, copy_of, tiny_config
):
    from mtgnav.data.format import DatasetError

    ds = copy_of(tiny_dataset)
    before = (ds / "manifest.json").read_bytes()
    with pytest.raises(DatasetError, match="other settings"):
        build_dataset(tiny_config(seed=6, frames_per_world=3), synth_specs(3, 6), ds, 1)
    with pytest.raises(DatasetError, match="3 worlds; this build asks for 4"):
        build_dataset(tiny_config(seed=6), synth_specs(4, 6), ds, 1)
    with pytest.raises(DatasetError, match="asks for 2"):
        build_dataset(tiny_config(seed=6), synth_specs(2, 6), ds, 1)
    assert (ds / "manifest.json").read_bytes() == before
    assert sorted(p.name for p in (ds / "worlds").glob("*.h5")) == [
        f"campus-{i:04d}.h5" for i in range(3)
    ]


# ------------------------------------------------------------------------------ checkpoints


def test_two_checkpoints_of_one_variant_are_labelled_by_folder_or_name(
    tiny_dataset, tmp_path, capsys
):
    runs = []
    for name in ("small", "other"):
        run = tmp_path / name
        argv = ["train", "--config", train_yaml(tmp_path / f"{name}.yaml", tiny_dataset, run)]
        assert mtgnav(argv) == 0
        runs.append(run / "checkpoints" / "last")
        captured = capsys.readouterr()
        assert "val loss" in captured.err  # logging is configured: per-epoch validation lines
        assert captured.out.startswith(f"finished {run}: 1 steps")
    out = tmp_path / "ev"
    argv = ["eval", "--data", tiny_dataset, "--split", "all", "--max-frames", "2"]
    argv += ["--generator", str(runs[0]), "--generator", f"mine={runs[1]}", "--out", str(out)]
    assert mtgnav([*argv, "--figure-frames", "0"]) == 0
    summary = json.loads((out / "results.json").read_text())["summary"]
    assert {"small/last", "mine"} <= set(summary)
    fails(
        ["eval", "--data", tiny_dataset, "--generator", runs[0], "--generator", runs[0]]
        + ["--out", tmp_path / "ev2"],
        capsys,
        "small/last",
        "label each",
    )
