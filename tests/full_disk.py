"""A full disk for tests: a small tmpfs filled to the last byte (needs root, else skipped)."""

from __future__ import annotations

import contextlib
import subprocess
from pathlib import Path

import pytest

FILLER = ".filler"


@pytest.fixture
def full_disk(tmp_path):
    """A folder on a tmpfs with no byte left (folders and empty files can still be made)."""
    disk = tmp_path / "full"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("mounting a small tmpfs needs root")
    try:
        with contextlib.suppress(OSError), open(disk / FILLER, "wb", buffering=0) as f:
            while True:
                f.write(b"\0" * 4096)
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def leftovers(disk: Path) -> list[str]:
    """Every file on the disk but the filler: what a failed command left behind."""
    return sorted(
        str(p.relative_to(disk)) for p in disk.rglob("*") if p.name != FILLER and not p.is_dir()
    )
