"""Writing results safely: every file appears whole or not at all, and one run owns an output folder.

:func:`atomic_path` gives a temporary name in the destination folder and
renames it onto the destination only once the file is complete and on the
disk (``fsync``, then ``os.replace``, atomic on one file system), so an interrupted run (Ctrl-C, a crash) never
leaves a truncated ``tables.md`` beside a valid ``summary.json``.
:func:`claim_folder` checks that an output folder can be written before any
computation and takes a lock file in it, so that two runs into one folder are
refused instead of mixing their files.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import socket
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import OutputError

LOCK_NAME = ".shaketable.lock"

#: Mode a new output file is created with, before the user's umask (0o022: ``rw-r--r--``, as any program's).
FILE_MODE = 0o666


def _new_temporary(path: Path) -> Path:
    """A new empty file beside ``path`` (``.<name>.<random>.part<suffix>``), of mode :data:`FILE_MODE` less the
    umask: unlike :func:`tempfile.mkstemp` (always 0600), so that a colleague reading a shared drive can read it."""
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}.part{path.suffix}"
        try:
            os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, FILE_MODE))
        except FileExistsError:
            continue
        return tmp
    raise OutputError(f"{path.parent}: cannot create a temporary file beside {path.name}")


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed onto ``path`` when the block ends without an error.

    The file follows the user's umask (:data:`FILE_MODE` less it), as a file the writer made in place would.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_temporary(path)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as fh:  # on the disk before it takes the name: a power cut leaves the old file or this
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="")
    return Path(path)


def write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def _dead_owner(owner: str) -> bool:
    """Whether a lock's ``"<host> pid <pid>"`` names a process of this host that no longer runs."""
    host, _, pid = owner.rpartition(" pid ")
    if host != socket.gethostname() or not pid.isdigit():
        return False  # another machine's run (a shared folder), or a lock this version did not write
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return False


@contextlib.contextmanager
def claim_folder(folder: Path) -> Iterator[Path]:
    """Create ``folder`` if needed, check it is writable, and hold its lock file while the block runs.

    Raises
    ------
    OutputError
        If the folder cannot be created or written, or another run holds its lock (a lock
        left by a process of this host that no longer runs is taken over).
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise OutputError(f"{folder}: cannot write the results there ({exc.strerror or exc})") from None
    lock = folder / LOCK_NAME
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, FILE_MODE)
    except FileExistsError:
        owner = lock.read_text(errors="replace").strip() or "?"
        if not _dead_owner(owner):
            raise OutputError(f"{folder}: another shaketable run ({owner}) is writing there; wait for it, or "
                              f"remove {lock} if no run is going on") from None
        # a run killed outright (SIGKILL, a batch system's time limit) left its lock: its process is gone
        lock.unlink(missing_ok=True)
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, FILE_MODE)
        except FileExistsError:
            raise OutputError(f"{folder}: another shaketable run is writing there") from None
    try:
        os.write(fd, f"{socket.gethostname()} pid {os.getpid()}".encode())
        os.close(fd)
        yield folder
    finally:
        lock.unlink(missing_ok=True)
