"""One run per folder: a lock file in the run's output folder.

The lock is an ``flock`` on ``<folder>/<name>`` held for the life of the process, so the
kernel drops it when the process dies, SIGKILL included: a live lock always means a live
run, and no stale lock can block anyone by mistake. The file's text names the holder
(pid, host, start time, command) for the message a second run prints. A clean exit
removes the file; a file left behind whose lock nobody holds is the trace of a run
that was killed, and only a resume (``train.resume``) takes it over.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
import socket
import sys
from pathlib import Path

from rl_uav.errors import ConfigError

RUN_LOCK = "run.lock"
REPORT_LOCK = "report.lock"

#: folder lock path -> open descriptor of the locks this process holds
_held: dict[str, int] = {}


class FolderBusy(ConfigError):
    """Another live process holds the folder's lock."""


class StaleLock(ConfigError):
    """The folder's lock was left by a run that is no longer running."""


def describe(holder: dict) -> str:
    """``run pid 123 on host h, started 2026-01-01T10:00:00 (python -m rl_uav.train ...)``"""
    command = f" ({holder['command']})" if holder.get("command") else ""
    return f"pid {holder.get('pid', '?')} on host {holder.get('host', '?')}, started {holder.get('start', '?')}{command}"


def busy_message(folder, holder: dict) -> str:
    return f"{folder} is in use by another run ({describe(holder)}): wait for it to finish or choose another folder"


def _read(fd: int) -> dict:
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 65536).decode("utf-8", "replace")
    try:
        holder = json.loads(text) if text.strip() else {}
    except ValueError:
        holder = {}
    return holder if isinstance(holder, dict) else {}


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except (ProcessLookupError, ValueError, TypeError):
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def acquire(folder: Path, name: str = RUN_LOCK, *, field: str = "hydra.run.dir") -> dict | None:
    """Hold ``folder/name`` for the rest of this process (or until :func:`release`).

    Raises :class:`FolderBusy` (a one-line ConfigError naming the other run) when a live
    process holds it. Returns the holder a killed run left in the file (its lock is
    free: a stale lock), else None; the caller takes it over or calls :func:`refuse_stale`.
    Holding it already is a no-op (returns what the first call found).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    key = str(path.resolve())
    if key in _held:
        return _held[key][1]
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read(fd)
            os.close(fd)
            raise FolderBusy(field, busy_message(folder, holder)) from None
        try:
            same_file = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same_file = False
        if same_file:
            break
        os.close(fd)  # the holder removed the file between our open and our lock: take the new one
    previous = _read(fd) or None
    me = {"pid": os.getpid(), "host": socket.gethostname(), "start": _dt.datetime.now().isoformat(timespec="seconds"),
          "command": " ".join([f"python -m {_main_module()}" if _main_module() else sys.argv[0], *sys.argv[1:]])}
    _write(fd, me)
    _held[key] = (fd, previous)
    return previous


def busy_holder(folder: Path, name: str = RUN_LOCK) -> dict | None:
    """The live holder of ``folder/name`` (its text), else None; creates nothing (a cheap
    early look, before an entry point loads torch: :func:`acquire` still decides)."""
    path = Path(folder) / name
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _read(fd)
    finally:
        os.close(fd)  # closing drops a lock this look took
    return None


def _write(fd: int, holder: dict) -> None:
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    os.write(fd, (json.dumps(holder) + "\n").encode())
    os.fsync(fd)


def refuse_stale(folder: Path, name: str = RUN_LOCK, *, field: str = "hydra.run.dir", hint: str = "resume it with train.resume=auto") -> None:
    """Put back the stale lock this process found (the evidence stays), let go, and raise :class:`StaleLock`."""
    path = Path(folder) / name
    fd, previous = _held.pop(str(path.resolve()))
    _write(fd, previous)
    os.close(fd)
    gone = not (previous.get("host") == socket.gethostname() and _pid_alive(previous.get("pid")))
    state = "that is no longer running" if gone else "whose process no longer holds it"
    raise StaleLock(field, f"{folder} holds the {name} of a run {state} ({describe(previous)}): {hint}, or delete {path} to start afresh over it")


def holds(folder: Path, name: str = RUN_LOCK) -> bool:
    return str((Path(folder) / name).resolve()) in _held


def release(folder: Path, name: str = RUN_LOCK) -> None:
    """Remove the lock file and drop the lock (a finished run leaves no lock)."""
    path = Path(folder) / name
    held = _held.pop(str(path.resolve()), None)
    if held is not None:
        try:
            path.unlink()  # while still holding it: a run that opened the old file sees it gone and retries
        except FileNotFoundError:
            pass
        os.close(held[0])


def _main_module() -> str:
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    return spec.name if spec is not None and spec.name else ""
