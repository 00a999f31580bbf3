"""The tool's temporary files and folders: recognisable, locked while their writer lives, and
removed by the next writer into the same folder when their writer was killed.

Every temporary entry is named ``.cutin-tmp-`` followed by random hex digits (no part of the
target's name: a temporary name is never longer than a name the target's folder takes), and
its writer holds an exclusive ``flock`` on it for as long as it exists.  A lock dies with the
process that holds it, so an entry with that prefix whose lock can be taken belongs to no
live writer: :func:`remove_stale` removes exactly those, and nothing without the prefix.
"""

from __future__ import annotations

import fcntl
import os
import secrets
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from types import FrameType

TEMP_PREFIX = ".cutin-tmp-"

_HELD = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def deferred_signals() -> Iterator[None]:
    """SIGINT and SIGTERM received in the block take effect when it ends (as if they arrived
    then): renaming a set of files into place or removing temporary files is never cut
    short halfway.  Outside the main thread (where Python runs no handler) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append(signum)

    previous = {s: signal.signal(s, hold) for s in _HELD}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if caught:
            signal.raise_signal(caught[0])


_LIVE: dict[Path, Temp] = {}
"""This process's temporary entries that still exist (removed at the end of a command even
where a signal cut the normal clean-up short)."""


class Temp:
    """A new temporary file (or folder) in ``folder``, locked by this process until
    :meth:`remove` (or until the process ends)."""

    def __init__(self, folder: Path, is_dir: bool = False) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        remove_stale(folder)
        with deferred_signals():  # (registered as soon as it exists)
            self.path, self._fd = _create(folder, is_dir)
            self.is_dir = is_dir
            _LIVE[self.path] = self

    def remove(self) -> None:
        """Removes the entry if it is still there (it was not renamed into place)."""
        with deferred_signals():
            if _LIVE.pop(self.path, None) is None:
                return
            with suppress(FileNotFoundError):
                if self.is_dir:
                    shutil.rmtree(self.path)
                else:
                    self.path.unlink()
            os.close(self._fd)

    def kept(self) -> None:
        """The entry was renamed into place: it is no longer temporary (its lock goes)."""
        if _LIVE.pop(self.path, None) is not None:
            os.close(self._fd)


def _create(folder: Path, is_dir: bool) -> tuple[Path, int]:
    while True:
        path = folder / f"{TEMP_PREFIX}{secrets.token_hex(8)}"
        try:
            if is_dir:
                path.mkdir()
                fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
            else:
                # 0o666 less the umask: results are ordinary files, not private ones.
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666)
        except FileExistsError:
            continue
        except FileNotFoundError:  # (a stale-file sweep removed the folder just made)
            continue
        fcntl.flock(fd, fcntl.LOCK_EX)
        # Between creating the entry and locking it, another process's sweep may have found
        # it unlocked and removed it: then it is made again.
        if same_file(path, fd):
            return path, fd
        os.close(fd)


def same_file(path: Path | str, fd: int) -> bool:
    """Whether ``path`` is still the file (or folder) open as ``fd``."""
    try:
        st = os.stat(path, follow_symlinks=False)
    except FileNotFoundError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def remove_stale(folder: Path) -> None:
    """Removes the temporary entries in ``folder`` left by killed writers (their lock is
    free); entries of live writers, and every name without the prefix, are left alone."""
    try:
        entries = [e for e in os.scandir(folder) if e.name.startswith(TEMP_PREFIX)]
    except OSError:
        return  # (a folder that cannot be listed: writing there fails with its own error)
    for entry in entries:
        try:
            # O_NONBLOCK: a fifo given the prefix would block the open until a writer came.
            fd = os.open(entry.path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except OSError:
            continue  # (gone already, a symbolic link, or not ours to read)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if same_file(entry.path, fd):
                if entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(entry.path, ignore_errors=True)
                else:
                    os.unlink(entry.path)
        except OSError:
            pass  # locked: its writer lives (or it went meanwhile)
        finally:
            os.close(fd)


def remove_own_temps() -> None:
    """Removes every temporary entry this process still has (the end of a command)."""
    for temp in list(_LIVE.values()):
        temp.remove()
