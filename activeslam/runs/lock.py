"""One writer per training workdir: an advisory lock on ``<workdir>/.lock``.

:func:`workdir_lock` holds ``fcntl.flock`` on that file for the whole run, with the holder's PID,
host and start time written in it, and removes the file when the run ends; a second writer is
refused at once with :class:`WorkdirBusy` naming that PID. The kernel drops a flock when its
process dies (``kill -9`` too), so a lock file left behind never blocks: only a live holder
does. Readers (evaluation) take no lock: checkpoints appear by an atomic rename.

Example::

    with workdir_lock("runs/d3qn"):
        ...  # train, log, checkpoint
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from typing import Iterator

LOCK_FILE = ".lock"


class WorkdirBusy(RuntimeError):
    """Another live process writes the workdir (its message is one line, for the CLI)."""


def check_unlocked(workdir: str) -> None:
    """Raise :class:`WorkdirBusy` if a live process holds ``workdir``'s lock (takes it not, writes nothing)."""
    path = os.path.join(workdir, LOCK_FILE)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return  # no lock file: no holder
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise WorkdirBusy(_busy(workdir, fd)) from None
    finally:
        os.close(fd)  # releases a shared lock taken


@contextlib.contextmanager
def workdir_lock(workdir: str) -> Iterator[None]:
    """Hold ``workdir``'s lock (creating the directory if need be) or raise :class:`WorkdirBusy`."""
    created = not os.path.isdir(workdir)
    os.makedirs(workdir, exist_ok=True)
    path = os.path.join(workdir, LOCK_FILE)
    fd = _acquire(workdir, path)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                   "since": time.strftime("%Y-%m-%d %H:%M:%S")}) + "\n").encode(), 0)
        yield
    finally:
        # Unlink while holding: a process that opened this file meanwhile sees it is gone (_acquire).
        if _is_path_of(fd, path):
            os.unlink(path)
        os.close(fd)
        if created:
            with contextlib.suppress(OSError):
                os.rmdir(workdir)  # only if the run wrote nothing else there


def _acquire(workdir: str, path: str) -> int:
    """An fd of ``path`` holding its exclusive flock."""
    attempts = 5  # a check_unlocked of another process holds a shared lock for an instant
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            attempts -= 1
            if attempts == 0:
                message = _busy(workdir, fd)
                os.close(fd)
                raise WorkdirBusy(message) from None
            os.close(fd)
            time.sleep(0.02)
            continue
        if _is_path_of(fd, path):
            return fd
        os.close(fd)  # its holder removed this file as we opened it: lock the one there now


def _is_path_of(fd: int, path: str) -> bool:
    try:
        return os.path.samestat(os.fstat(fd), os.stat(path))
    except FileNotFoundError:
        return False


def _busy(workdir: str, fd: int) -> str:
    try:
        holder = json.loads(os.pread(fd, 4096, 0))
        who = f"PID {holder['pid']}"
        if holder.get("host") != socket.gethostname():
            who += f" on {holder.get('host')}"
        who += f" (since {holder['since']})"
    except (OSError, ValueError, KeyError, TypeError):
        who = "another process"  # it has locked the file but not yet written itself in
    return f"{workdir} is being written by {who}; wait for it or choose another --workdir"
