"""Atomic file writes (a reader sees the old file or the new one, never half of either), the temp
files interrupted writes leave behind, folder locks, and output-folder checks.

Every output flatplay writes (run directories, checkpoints, reports, images) goes through here:
the bytes go to a hidden temporary file ``.<name>.tmp-XXXXXXXX<suffix>`` in the same folder, are
flushed to disk, and replace the target with ``os.replace``. A process killed mid-write leaves
such a temp file; :func:`remove_temps` clears them when the folder's next run starts (under its
lock, :func:`folder_lock`). A full disk (``ENOSPC``/``EDQUOT``) is reported as one
:class:`~flatplay.errors.FlatplayError` naming the file and "no space left on device".

Fault injection (tests only): with ``FLATPLAY_KILL_AT=PATTERN[:N]`` in the environment, the N-th
write (default 1) of a file whose name or ``parent/name`` matches the fnmatch ``PATTERN`` (e.g.
``resume.npz:3``, ``resume_cache/*.npz``, ``steps.jsonl:2``) writes half of its bytes (into the temp
file, or as a partial line for :func:`append_line`) and then SIGKILLs the process: the worst moment
for a crash. Each matching write counts N down in ``os.environ``, so the count is visible state.
"""

from __future__ import annotations

import errno
import fcntl
import io
import json
import os
import signal
import tempfile
from contextlib import contextmanager
from fnmatch import fnmatch
from pathlib import Path
from typing import Any, Iterator, NoReturn

import numpy as np

from flatplay.errors import ConfigError, FlatplayError

TEMP_MARK = ".tmp-"  # temp files are ".<target name>.tmp-<random><suffix>"
LOCK_NAME = ".flatplay.lock"
KILL_AT = "FLATPLAY_KILL_AT"
NO_SPACE = (errno.ENOSPC, errno.EDQUOT)
SPECIAL_ROOTS = ("/proc", "/sys", "/dev")


def no_space(path: str | os.PathLike, error: OSError) -> FlatplayError | None:
    """The one-line error for a write of ``path`` that failed because the disk is full, else None."""
    if error.errno in NO_SPACE:
        return FlatplayError(f"{path}: no space left on device (free some space, then run the command again)")
    return None


def raise_disk_full(path: str | os.PathLike, error: OSError) -> NoReturn:
    """Re-raise a failed write of ``path``: as the one-line :func:`no_space` error when the disk is
    full, else as it is."""
    full = no_space(path, error)
    if full is None:
        raise error
    raise full from None


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``.

    Use for writers that want a file name (OpenCV, imageio, torch.save). The temporary file keeps
    the target's suffix unless ``suffix`` is given, so that writers that choose a format by
    extension keep working.
    """
    path = Path(path)
    tmp_path: Path | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMP_MARK}",
                                   suffix=suffix if suffix is not None else path.suffix, dir=path.parent)
        os.close(fd)
        tmp_path = Path(tmp)
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        yield tmp_path
        if _kill_here(path):
            os.truncate(tmp_path, tmp_path.stat().st_size // 2)
            _die()
        with open(tmp_path, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp_path, path)
    except OSError as e:
        raise_disk_full(path, e)
    finally:
        if tmp_path is not None and tmp_path.exists():
            tmp_path.unlink()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any, indent: int | None = 2) -> None:
    write_text(path, json.dumps(obj, indent=indent, default=_json_default) + "\n")


def write_npz(path: str | os.PathLike, **arrays: np.ndarray) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_bytes(path, buf.getvalue())


def append_line(path: str | os.PathLike, line: str) -> None:
    """Append one line and flush it to disk (for ``steps.jsonl``-style logs).

    A crash can leave at most a partial last line; readers of such logs skip lines that do not parse.
    """
    data = line.rstrip("\n") + "\n"
    try:
        with open(path, "a", encoding="utf-8") as f:
            if _kill_here(Path(path)):
                f.write(data[: len(data) // 2])
                f.flush()
                _die()
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        raise_disk_full(path, e)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


# --- temp files of interrupted writes -----------------------------------------------------------------
def is_temp(path: str | os.PathLike, names: tuple[str, ...] = ()) -> bool:
    """Whether ``path`` is the temp file of an interrupted atomic write: ``.<name>.tmp-*``, or, for
    each fnmatch pattern in ``names``, ``.<name>.*`` (what writes before the ``.tmp-`` mark left)."""
    name = Path(path).name
    if not name.startswith(".") or name == LOCK_NAME:
        return False
    return TEMP_MARK in name or any(fnmatch(name, f".{pattern}.*") for pattern in names)


def remove_temps(folder: str | os.PathLike, names: tuple[str, ...] = ()) -> list[Path]:
    """Remove the temp files that interrupted atomic writes left in ``folder`` (not its subfolders;
    see :func:`is_temp` for ``names``) and return them. Call it only while holding the folder's
    :func:`folder_lock`: a running writer's temp file looks the same."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = [p for p in folder.iterdir() if p.is_file() and is_temp(p, names)]
    for p in removed:
        p.unlink()
    return removed


# --- folder locks ---------------------------------------------------------------------------------------
@contextmanager
def folder_lock(folder: str | os.PathLike, hint: str = "") -> Iterator[Path]:
    """Hold an exclusive lock on ``folder`` (created if missing) for the ``with`` block, so that two
    processes never write one run directory or training output folder at once.

    The lock is ``fcntl.flock`` on ``folder/.flatplay.lock``, which holds the owner's pid; the
    kernel drops it when the process ends, however it ends, so a stale lock file is harmless (it is
    left in place: removing it would race with the next owner). A second holder, in this process or
    another, gets a :class:`FlatplayError` "``folder`` is in use by another process (pid N)" plus
    ``hint``. The lock file is written in place, not atomically: it must keep its inode.
    """
    folder = Path(folder)
    lock = folder / LOCK_NAME
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
    except OSError as e:
        raise_disk_full(lock, e)
    try:
        _take(fd, folder, hint)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield lock
    finally:
        os.close(fd)  # releases the lock


def check_unlocked(folder: str | os.PathLike, hint: str = "") -> None:
    """Refuse (as :func:`folder_lock` would) if another holder has ``folder`` locked now; creates
    nothing (a folder without a lock file is not in use)."""
    lock = Path(folder) / LOCK_NAME
    if not lock.is_file():
        return
    fd = os.open(lock, os.O_RDONLY)
    try:
        _take(fd, Path(folder), hint)
    finally:
        os.close(fd)


def _take(fd: int, folder: Path, hint: str) -> None:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
        raise FlatplayError(f"{folder} is in use by another process (pid {pid}){hint}") from None


# --- output folders ---------------------------------------------------------------------------------
def check_output_folder(path: str | os.PathLike, what: str = "--out") -> Path:
    """Refuse, before any work, an output folder that cannot be one: an empty name, a place under
    /proc, /sys or /dev (e.g. /dev/null), a path through an existing file, or a folder (or its
    nearest existing parent) that is not writable. Creates nothing; returns the path."""
    text = os.fspath(path)
    if not text.strip():
        raise ConfigError(f"{what} must name a folder, got {text!r}")
    full = Path(os.path.realpath(text))
    for root in SPECIAL_ROOTS:
        if full == Path(root) or Path(root) in full.parents:
            raise ConfigError(f"{what} {text} is under {root}, which cannot hold output files")
    existing = full
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{what} {text}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {text}: {existing} is not writable")
    return Path(text)


def check_output_file(path: str | os.PathLike, what: str = "output", suffixes: tuple[str, ...] = ()) -> Path:
    """Refuse, before any work, an output file that cannot be written: an empty name, a name that
    does not end in one of ``suffixes`` (when given: what the file will hold, e.g. ``(".png",)``), a
    folder, an existing non-regular file (``/dev/null``, a fifo), or a place
    :func:`check_output_folder` refuses for its folder (under /proc, /sys, /dev; through a file; not
    writable). Creates nothing."""
    text = os.fspath(path)
    if not text.strip():
        raise ConfigError(f"{what} must name a file, got {text!r}")
    target = Path(text)
    if target.is_dir():
        raise ConfigError(f"{what} {text} is a folder; give a file name")
    if suffixes and target.suffix.lower() not in suffixes:
        raise ConfigError(f"{what}: expected a {' or '.join(suffixes)} file name, got {text!r}")
    if not os.path.lexists(target):
        check_output_folder(text, what=what)  # its nearest existing folder must take new files
        return target
    if not target.is_file():
        raise ConfigError(f"{what} {text} exists and is not a regular file")
    check_output_folder(target.absolute().parent, what=f"{what} {text}: its folder")  # os.replace writes there
    return target


# --- fault injection (see the module docstring) -------------------------------------------------------
def _kill_here(path: Path) -> bool:
    spec = os.environ.get(KILL_AT)
    if not spec:
        return False
    pattern, sep, count = spec.rpartition(":")
    if not sep or not count.isdigit():
        pattern, count = spec, "1"
    if not (fnmatch(path.name, pattern) or fnmatch(f"{path.parent.name}/{path.name}", pattern)):
        return False
    left = int(count) - 1
    os.environ[KILL_AT] = f"{pattern}:{left}"
    return left == 0


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)
