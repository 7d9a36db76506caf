"""Results folders: one run at a time, nothing lost, nobody's results overwritten.

Every command that writes results (``wbc experiment``, ``wbc sweep``, ``wbc run``)
opens its ``--out`` folder with :func:`open_results` (issue 16, "results are safe"):

- **a lock**: ``DIR/.wbc.lock``, an ``fcntl.flock`` held while the command runs
  (the file names its pid, host, command and start time, and is removed on
  exit).  A second command into the same folder is refused with what holds it.
  The kernel releases the lock of a process that died (killed, machine
  restarted), so a lock file left behind is *stale*: it is taken over, and the
  takeover is said on stderr.
- **ownership**: a folder that already holds results (:data:`RESULT_FILES`:
  a ``metrics.json``, a sweep's ``runs.jsonl``, figures, the learned model ...)
  is refused, unless ``force``: then exactly those files are removed first;
  nothing else in the folder is touched.  ``resume`` (``wbc sweep --resume``)
  keeps them, for the caller to continue.
- **atomic writes**: :func:`write_text` / :func:`write_json` write a temporary
  file beside the target, ``fsync`` it and rename it over the target
  (``os.replace``): a reader, or a crash, sees the old file or the new one,
  never half of one.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import json
import os
import shutil
import socket
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from wbc.errors import WbcError

LOCK_NAME = ".wbc.lock"
#: what wbc writes into a results folder (files, folders and globs); what
#: ``--force`` removes, and what makes a folder "hold results"
RESULT_FILES = ("metrics.json", "runs.npz", "carry_stage.json", "demos", "log.npz",
                "force.png", "joints.png", "trajectories.png", "interference.png", "separation.png",
                "distance_beta.png", "report.html", "runs.jsonl", "sweep.json", "variants",
                "worst", "sweep_*.png")


class FolderInUse(WbcError):
    """Another wbc run holds the results folder's lock."""


@contextlib.contextmanager
def _atomic(path: str | Path, mode: str) -> Iterator[Any]:
    """A file to write that replaces ``path`` only once it is whole: a
    temporary file beside it, flushed and fsync-ed, renamed over it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (a temporary file beside it, fsync,
    ``os.replace``); return the path."""
    with _atomic(path, "w") as f:
        f.write(text)
    return Path(path)


def write_json(path: str | Path, data: Any) -> Path:
    """``data`` as indented JSON at ``path``, atomically (see :func:`write_text`)."""
    return write_text(path, json.dumps(data, indent=2))


def save_npz(path: str | Path, **arrays: Any) -> Path:
    """``numpy.savez`` to ``path``, atomically (see :func:`write_text`)."""
    import numpy as np

    with _atomic(path, "wb") as f:
        np.savez(f, **arrays)
    return Path(path)


def previous_results(folder: str | Path) -> list[str]:
    """The names of the results (:data:`RESULT_FILES`) already in ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found: list[str] = []
    for pattern in RESULT_FILES:
        for p in sorted(folder.glob(pattern)):
            if p.name not in found:
                found.append(p.name)
    return found


def clear_results(folder: str | Path) -> list[str]:
    """Remove the results (:data:`RESULT_FILES`) from ``folder``; return their names."""
    folder = Path(folder)
    gone = previous_results(folder)
    for name in gone:
        p = folder / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()
    return gone


def _describe(info: dict) -> str:
    parts = [f"pid {info.get('pid', '?')}"]
    if info.get("host") and info.get("host") != socket.gethostname():
        parts.append(f"on {info['host']}")
    if info.get("command"):
        parts.append(f"`{info['command']}`")
    if info.get("since"):
        parts.append(f"since {info['since']}")
    return ", ".join(parts)


class FolderLock:
    """The lock of one results folder (see the module docstring): ``acquire``
    raises :class:`FolderInUse` when another run holds it; ``stale`` is the
    record of a dead run whose lock file was taken over (else None)."""

    def __init__(self, folder: str | Path, command: str) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.command = command
        self.fd: int | None = None
        self.stale: dict | None = None

    def acquire(self) -> FolderLock:
        for _ in range(5):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                info = _read_info(fd)
                os.close(fd)
                raise FolderInUse(
                    f"{self.folder} is in use by another wbc run ({_describe(info)}); wait for "
                    "it to finish, or give another --out") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:           # its holder removed it as we opened it: open it anew
                os.close(fd)
                continue
            old = _read_info(fd)
            self.stale = old or None
            info = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command,
                    "since": _dt.datetime.now().isoformat(timespec="seconds")}
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(info).encode(), 0)
            os.fsync(fd)
            self.fd = fd
            return self
        raise FolderInUse(f"{self.folder}: could not take its lock {self.path} (another run "
                          "keeps replacing it)")

    def release(self) -> None:
        if self.fd is None:
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)
        os.close(self.fd)
        self.fd = None


def _read_info(fd: int) -> dict:
    try:
        raw = os.pread(fd, 4096, 0)
        info = json.loads(raw.decode()) if raw.strip() else {}
    except (OSError, ValueError):
        info = {"pid": "?"}
    return info if isinstance(info, dict) else {"pid": "?"}


@contextlib.contextmanager
def open_results(folder: str | Path, command: str, *, force: bool = False,
                 resume: bool = False, label: str = "wbc") -> Iterator[Path]:
    """Hold ``folder`` for one run (see the module docstring): create it, take
    its lock (released when the block ends, however it ends), refuse it when it
    holds results (``force``: remove them first; ``resume``: keep them).
    ``command`` is recorded in the lock; ``label`` prefixes the notes on stderr
    (``wbc experiment``)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise WbcError(f"--out {folder} is a file, not a folder; give a folder")
    folder.mkdir(parents=True, exist_ok=True)
    lock = FolderLock(folder, command).acquire()
    try:
        if lock.stale:
            print(f"{label}: note: {folder} had the lock of a run that did not finish "
                  f"({_describe(lock.stale)}); taken over", file=sys.stderr)
        found = previous_results(folder)
        if found and not resume:
            if not force:
                shown = ", ".join(found[:4]) + (", ..." if len(found) > 4 else "")
                raise WbcError(f"--out {folder} holds the results of another run ({shown}); "
                               "give another --out, or add --force to replace them")
            clear_results(folder)
            print(f"{label}: --force: removed the previous results in {folder} "
                  f"({len(found)} file(s) or folder(s))", file=sys.stderr)
        yield folder
    finally:
        lock.release()
