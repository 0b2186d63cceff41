"""Atomic writes: a failed write names the user's file and leaves nothing; temporaries a killed
run left behind are removed by the next write of the same target, and nothing else is."""

import errno
import os
import time

import pytest

import mtgnav._io as io
from mtgnav._io import (
    atomic_path,
    atomic_write_json,
    claim_outputs,
    disk_error,
    named_write,
    remove_stale_temporaries,
    removed_on_error,
)
from mtgnav.errors import MtgnavError, user_message


def _full(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EIO])
def test_a_failed_write_names_the_target_and_removes_the_temporary(tmp_path, code):
    target = tmp_path / "results.json"
    with pytest.raises(OSError) as e, atomic_path(target) as tmp:
        tmp.write_text("half")
        raise OSError(code, os.strerror(code), str(tmp))  # as the OS reports it: the temporary
    assert e.value.errno == code and e.value.filename == str(target)
    assert list(tmp_path.iterdir()) == []
    assert user_message(e.value).startswith(f"{target}: {os.strerror(code)}")


def test_a_failure_at_the_rename_or_fsync_names_the_target(tmp_path, monkeypatch):
    target = tmp_path / "a.json"
    monkeypatch.setattr(io.os, "fsync", _full)
    with pytest.raises(OSError, match="No space") as e:
        atomic_write_json(target, {"a": 1})
    assert e.value.filename == str(target) and list(tmp_path.iterdir()) == []


def test_an_error_about_another_file_keeps_its_name(tmp_path):
    with pytest.raises(FileNotFoundError) as e, atomic_path(tmp_path / "out.json"):
        open(tmp_path / "missing-input.txt")
    assert e.value.filename == str(tmp_path / "missing-input.txt")


def test_library_errors_that_say_the_disk_is_full_become_os_errors_naming_the_file(tmp_path):
    class SafetensorError(Exception):
        pass

    err = disk_error(tmp_path / "w", SafetensorError("No space left on device (os error 28)"))
    assert isinstance(err, OSError) and err.errno == errno.ENOSPC
    assert err.filename == str(tmp_path / "w")
    err = disk_error(tmp_path / "b", Exception("database or disk is full"))
    assert err.errno == errno.ENOSPC
    assert disk_error(tmp_path / "x", ValueError("a bug")) is None
    assert disk_error(tmp_path / "x", MtgnavError("disk is full, says the user's file")) is None
    with pytest.raises(OSError) as e, named_write(tmp_path / "w"):
        raise SafetensorError("I/O error: Disk quota exceeded (os error 122)")
    assert e.value.errno == errno.EDQUOT and e.value.filename == str(tmp_path / "w")


def _plant(path, age_s):
    path.write_bytes(b"x" * 1000)
    old = time.time() - age_s
    os.utime(path, (old, old))
    return path


def test_a_write_removes_stale_temporaries_of_its_target_only(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "PROCESS_START", time.time())
    stale = _plant(tmp_path / ".tmp-shard.h5.k2x_9abc", 3600)
    stale_dir = tmp_path / ".tmp-last-ab12cd34"
    stale_dir.mkdir()
    _plant(stale_dir / "weights.safetensors", 3600)
    os.utime(stale_dir, (time.time() - 3600,) * 2)
    young = tmp_path / ".tmp-shard.h5.zzzzzzzz"  # a process beside this one is writing it
    young.write_bytes(b"y")
    os.utime(young, (time.time() + 60,) * 2)
    mine = [
        _plant(tmp_path / ".tmp-shard.h5.notes", 3600),  # not the temporary naming
        _plant(tmp_path / ".tmp-other.h5.k2x_9abc", 3600),  # another target's
        _plant(tmp_path / "tmp-shard.h5.k2x_9abc", 3600),
    ]
    (tmp_path / ".tmp-shard.h5.linkabcd").symlink_to(mine[0])
    with atomic_path(tmp_path / "shard.h5") as tmp:
        tmp.write_bytes(b"new")
    assert not stale.exists() and young.exists() and all(p.exists() for p in mine)
    assert (tmp_path / ".tmp-shard.h5.linkabcd").is_symlink()
    assert remove_stale_temporaries(tmp_path / "last") == [stale_dir]
    assert not stale_dir.exists()


def test_a_killed_build_leaves_no_temporary_after_the_rerun(tmp_path, tiny_config):
    from mtgnav.data.builder import build_dataset, synth_specs

    out = tmp_path / "ds"
    stale = tmp_path / "ds" / "worlds" / ".tmp-campus-0000.h5.a1b2c3d4"
    stale.parent.mkdir(parents=True)
    _plant(stale, 86400)  # what kill -9 in mid-shard left yesterday
    build_dataset(tiny_config(frames_per_world=2), synth_specs(1, 0), out, 1, progress=False)
    assert sorted(p.name for p in (out / "worlds").iterdir()) == [
        "campus-0000.h5",
        "campus-0000.json",
    ]


def test_removed_on_error_removes_what_the_block_wrote_and_keeps_the_rest(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "old.gif").write_text("kept: not written by the block")
    with pytest.raises(OSError), removed_on_error(tmp_path, ["*.json", "*.gif"]):
        (tmp_path / "run.json").write_text("{}")
        _full()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "old.gif"]


def test_claim_outputs_refuses_earlier_results_or_clears_them(tmp_path):
    (tmp_path / "plan.json").write_text("{}")
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(MtgnavError, match=r"holds earlier results \(plan.json\).*--overwrite"):
        claim_outputs(tmp_path, ["plan.json", "plan.png"], overwrite=False)
    claim_outputs(tmp_path, ["plan.json", "plan.png"], overwrite=True)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]
    (tmp_path / "f").write_text("")
    with pytest.raises(MtgnavError, match="is a file, not a folder"):
        claim_outputs(tmp_path / "f", ["x"], overwrite=True)
