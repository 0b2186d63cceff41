"""Atomic file writes: a killed process leaves either the old file or the new one, never half.

Every writer goes through ``atomic_path`` (files) or ``remove_stale_temporaries`` +
``named_write`` (temporary folders: checkpoints, bags): a write that fails (a full disk, a
quota, an I/O error) raises an ``OSError`` naming the file the user asked for, never the hidden
temporary, and the temporary is removed. Temporaries are named ``.tmp-<target name>.`` (or
``-``) and 8 random characters; those a killed earlier run left behind are removed by the next
write of the same target, only if they are older than this process.
"""

from __future__ import annotations

import contextlib
import errno as errno_codes
import glob
import hashlib
import json
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

# When this process started (its first import of mtgnav): temporaries older than this were left
# by an earlier, killed run; younger ones may belong to a process working beside this one.
PROCESS_START = time.time()


def unwritable(path: Path, e: OSError) -> OSError:
    """The error for a temporary that cannot be created beside ``path``, naming ``path``."""
    return type(e)(e.errno, f"cannot write here ({e.strerror or e})", os.fspath(path))


# Messages of the non-OSError exceptions some libraries raise for a failed write (safetensors'
# SafetensorError "No space left on device (os error 28)", sqlite3's "database or disk is full").
_OS_ERROR_NUMBER = re.compile(r"os error (\d+)")
_DISK_FULL_TEXT = ("no space left", "disk is full", "disk quota")


def disk_error(path: str | os.PathLike, e: BaseException, tmp: str | os.PathLike | None = None):
    """``e`` as an ``OSError`` naming ``path`` when it is a failed write of ``path`` (or of its
    temporary ``tmp``); None when it is something else (a bug, or an error about another file).

    An ``OSError`` about no file, or about the temporary, is a failure of this write; so is a
    library's exception whose message carries an OS error number or says the disk is full.
    """
    from mtgnav.errors import MtgnavError

    if isinstance(e, MtgnavError):
        return None
    if isinstance(e, OSError):
        name = os.fspath(e.filename) if e.filename is not None else None
        if name is not None and name != os.fspath(path):
            if tmp is None or not name.startswith(os.fspath(tmp)):
                return None
        return type(e)(e.errno, e.strerror or str(e) or type(e).__name__, os.fspath(path))
    text = str(e)
    number = _OS_ERROR_NUMBER.search(text)
    if number:
        code = int(number.group(1))
        return OSError(code, os.strerror(code), os.fspath(path))
    if any(t in text.lower() for t in _DISK_FULL_TEXT):
        return OSError(errno_codes.ENOSPC, os.strerror(errno_codes.ENOSPC), os.fspath(path))
    return None


@contextlib.contextmanager
def named_write(path: str | os.PathLike, tmp: str | os.PathLike | None = None) -> Iterator[None]:
    """Turn a failed write inside the block into an ``OSError`` naming ``path`` (see
    ``disk_error``); other exceptions pass unchanged."""
    try:
        yield
    except Exception as e:
        err = disk_error(path, e, tmp)
        if err is None:
            raise
        raise err from e


def stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """The temporaries of ``path`` that a killed earlier run left beside it: named as this
    module (and ``tempfile``) names them, regular files or folders (no links), older than
    this process. A user's file matches only if named ``.tmp-<name>.XXXXXXXX`` itself."""
    path = Path(path)
    name = re.compile(rf"\.tmp-{re.escape(path.name)}[.-][a-z0-9_]{{8}}")
    found = []
    for cand in path.parent.glob(f".tmp-{glob.escape(path.name)}*"):
        if not name.fullmatch(cand.name) or cand.is_symlink():
            continue
        try:
            if cand.lstat().st_mtime < PROCESS_START:
                found.append(cand)
        except OSError:  # removed meanwhile
            continue
    return found


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove ``stale_temporaries(path)``; returns what was removed."""
    removed = stale_temporaries(path)
    for cand in removed:
        if cand.is_dir():
            shutil.rmtree(cand, ignore_errors=True)
        else:
            cand.unlink(missing_ok=True)
    return removed


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    The temporary name starts with ``.tmp-`` so that readers that glob for data never see it.
    A failed write (full disk, quota, I/O error: in the block, at fsync or at the rename) raises
    an ``OSError`` naming ``path``; the temporary is removed in every case, and so are stale
    temporaries of ``path`` left by a killed earlier run.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".tmp-{path.name}.", dir=path.parent)
    except OSError as e:  # name the file the user asked for, not the temporary
        raise unwritable(path, e) from e
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
    tmp_path = Path(tmp)
    try:
        with named_write(path, tmp_path):
            yield tmp_path
            with open(tmp_path, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def writable_dir(path: str | os.PathLike, what: str = "--out") -> Path:
    """Create folder ``path`` (and parents) if needed; MtgnavError naming it when that fails.

    Catches an output path that is a file, that lies under a file, or that cannot be created
    (permissions, read-only or full disk) before any work is done.
    """
    from mtgnav.errors import MtgnavError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise MtgnavError(f"{what} {path}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MtgnavError(f"{what} {path}: cannot create the folder ({e.strerror or e})") from e
    if not os.access(path, os.W_OK | os.X_OK):
        raise MtgnavError(f"{what} {path}: the folder is not writable")
    return path


def writable_file(path: str | os.PathLike, what: str = "--out") -> Path:
    """Check that file ``path`` can be written (its folder is created); MtgnavError if not."""
    from mtgnav.errors import MtgnavError

    path = Path(path)
    if path.is_dir():
        raise MtgnavError(f"{what} {path}: is a folder, not a file")
    writable_dir(path.parent, what=f"{what} {path}: folder")
    return path


def _signatures(folder: Path, patterns: Sequence[str]) -> dict[Path, tuple[int, int]]:
    sig = {}
    for pattern in patterns:
        for p in folder.glob(pattern):
            with contextlib.suppress(OSError):
                st = p.lstat()
                sig[p] = (st.st_ino, st.st_mtime_ns)
    return sig


@contextlib.contextmanager
def removed_on_error(folder: str | os.PathLike, patterns: Sequence[str]) -> Iterator[None]:
    """If the block raises, remove the files in ``folder`` matching ``patterns`` (globs) that it
    wrote or replaced: a command that fails half-way (a full disk) leaves none of its outputs,
    so that rerunning it is not refused as "earlier results"."""
    folder = Path(folder)
    before = _signatures(folder, patterns)
    try:
        yield
    except BaseException:
        for p, sig in _signatures(folder, patterns).items():
            if before.get(p) != sig and not p.is_dir():
                with contextlib.suppress(OSError):
                    p.unlink()
        raise


def claim_outputs(
    out: str | os.PathLike, patterns: Sequence[str], overwrite: bool, what: str = "--out"
) -> Path:
    """Check folder ``out`` for the outputs of an earlier run (files matching ``patterns``):
    refused (MtgnavError naming the first) unless ``overwrite``, which removes them first."""
    from mtgnav.errors import MtgnavError

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise MtgnavError(f"{what} {out}: is a file, not a folder")
    earlier = sorted(p for p in _signatures(out, patterns) if not p.is_dir())
    if earlier and not overwrite:
        raise MtgnavError(
            f"{what} {out}: holds earlier results ({earlier[0].name}); pass --overwrite to "
            "replace them, or choose another folder"
        )
    for p in earlier:
        p.unlink()
    return out
