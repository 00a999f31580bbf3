"""Output folders (``--out``): claimed for a command's whole run, written all at once.

A claimed folder holds files of the tool's own beside the results:

- ``.cutin-lock`` while a run writes there, locked (``flock``) by it and holding its pid: a
  second run into the same folder fails at once, naming that pid (the file goes when the
  run ends; one left by a killed run holds no lock and is taken over);
- ``.cutin-manifest.json``, the files the last run wrote there (paths relative to the folder).

Files staged for a claimed folder are written into one temporary folder inside it
(:mod:`verify.report.temps`) and moved into place together when the command succeeds
(:func:`commit_outputs`); then the files the manifest listed that this run did not write are
removed.  Nothing the manifest does not list is ever replaced or removed (``--out .`` is safe):
a run that would overwrite such a file fails, naming it.  A run that fails or is interrupted
moves nothing, so the folder keeps the earlier run's files and manifest.  SIGINT and SIGTERM
wait until the moves are done; a SIGKILL in those milliseconds leaves a manifest with
``"complete": false`` that lists the old and the new files, all of which the next run
replaces or removes.

A resumable store written as the run goes (``bench falsify``'s ``DIR/runs/``) is written
directly, not staged: the manifest never lists it, so it is never removed.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path, PurePosixPath
from typing import Any

from cases.base import InputError
from verify.inputs import load_json_object, shown
from verify.report.temps import TEMP_PREFIX, Temp, deferred_signals, remove_own_temps, same_file

LOCK_NAME = ".cutin-lock"
MANIFEST_NAME = ".cutin-manifest.json"
MANIFEST_FORMAT = "cutin-verifier output manifest"
MANIFEST_VERSION = 1
RESERVED = (LOCK_NAME, MANIFEST_NAME)
NAME_MAX = 255
"""The longest file name (bytes) Linux's and macOS's file systems take: a manifest entry
with a longer name cannot be a file the tool wrote."""


def _manifest_error(path: Path, why: str) -> InputError:
    return InputError(f"{shown(path)}: malformed manifest ({why}); it lists the files cutin "
                      "wrote in that folder: remove it, or choose another folder")


def _checked_entry(entry: Any, path: Path) -> str:
    """One listed file: a relative path below the folder, never one of the tool's own."""
    if not isinstance(entry, str) or not entry:
        raise _manifest_error(path, f"{entry!r} is not a file name")
    parts = PurePosixPath(entry).parts
    if (entry.startswith("/") or "\\" in entry or "\0" in entry
            or any(p in (".", "..") for p in entry.split("/"))
            or "/".join(parts) != entry):
        raise _manifest_error(path, f"{entry!r} is not a plain relative path")
    if parts[0] in RESERVED or any(p.startswith(TEMP_PREFIX) for p in parts):
        raise _manifest_error(path, f"{entry!r} is one of the tool's own files")
    # A name no file system takes, or one that cannot be a file name at all (a lone
    # surrogate), would fail only halfway through the commit, after files had moved.
    try:
        too_long = any(len(os.fsencode(p)) > NAME_MAX for p in parts)
    except UnicodeEncodeError:
        raise _manifest_error(path, f"{entry!r} is not a file name") from None
    if too_long:
        raise _manifest_error(path, f"{entry[:40]!r}... holds a name over {NAME_MAX} bytes")
    return entry


def read_manifest(folder: Path) -> set[str]:
    """The files the manifest of ``folder`` lists (none without a manifest), validated in
    full: a malformed manifest is refused (InputError naming it), never half-used."""
    path = folder / MANIFEST_NAME
    if not os.path.lexists(path):
        return set()
    doc = load_json_object(path)
    expected = {"format", "version", "complete", "files"}
    if set(doc) != expected:
        raise _manifest_error(path, f"keys {sorted(doc)}, expected {sorted(expected)}")
    if doc["format"] != MANIFEST_FORMAT or doc["version"] != MANIFEST_VERSION:
        raise _manifest_error(path, f"format {doc['format']!r} version {doc['version']!r}")
    if not isinstance(doc["complete"], bool):
        raise _manifest_error(path, "'complete' is not true or false")
    if not isinstance(doc["files"], list):
        raise _manifest_error(path, "'files' is not a list")
    files = [_checked_entry(e, path) for e in doc["files"]]
    if len(set(files)) != len(files):
        raise _manifest_error(path, "a file is listed twice")
    return set(files)


def _write_manifest(folder: Path, files: set[str], complete: bool) -> None:
    doc = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "complete": complete,
           "files": sorted(files)}
    try:
        temp = Temp(folder)
        try:
            temp.path.write_text(json.dumps(doc, indent=1) + "\n")
            os.replace(temp.path, folder / MANIFEST_NAME)
            temp.kept()
        finally:
            temp.remove()
    except OSError as err:
        raise InputError(f"{shown(folder / MANIFEST_NAME)}: cannot write ({err.strerror})"
                         ) from None


def _lock(folder: Path, what: str) -> int:
    """The folder's lock, taken without waiting (a second run fails at once)."""
    path = folder / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = os.read(fd, 32).decode("ascii", "replace").strip()
            os.close(fd)
            pid = f" (pid {other})" if other.isdigit() else ""
            raise InputError(f"{what} {shown(folder)}: another cutin run{pid} is writing "
                             "there; wait for it to end or choose another folder") from None
        # The run that held it removes the file as it ends: a lock taken on the removed
        # file guards nothing, so it is taken again on the new one.
        if same_file(path, fd):
            break
        os.close(fd)
    if not stat.S_ISREG(os.fstat(fd).st_mode) or os.fstat(fd).st_nlink != 1:
        # (a hard link to a file elsewhere would be truncated to the pid below)
        os.close(fd)
        raise InputError(f"{what} {shown(folder)}: {shown(path)} is not the tool's lock file "
                         "(not a regular file, or linked elsewhere); move it away")
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


def _unlock(folder: Path, fd: int) -> None:
    """Removes the lock file (still locked, see :func:`_lock`), then releases the lock."""
    with suppress(FileNotFoundError):
        os.unlink(folder / LOCK_NAME)
    os.close(fd)


def _inside(folder: Path, rel: str) -> Path | None:
    """``folder/rel`` if no folder on the way is a symbolic link (a listed file is never
    reached through a link out of the folder), else None."""
    path = folder
    for part in PurePosixPath(rel).parts[:-1]:
        path = path / part
        if path.is_symlink() or not path.is_dir():
            return None
    return path / PurePosixPath(rel).name


class OutputFolder:
    """A folder claimed for this run: locked, its manifest read, its stale temporary entries
    removed; files staged for it wait in one temporary folder until :meth:`commit`."""

    def __init__(self, path: Path, what: str) -> None:
        if os.path.lexists(path) and not path.is_dir():
            raise InputError(f"{what} {shown(path)}: exists and is not a folder")
        try:
            path.mkdir(parents=True, exist_ok=True)
            self._lock = _lock(path, what)
        except OSError as err:
            raise InputError(f"{what} {shown(path)}: cannot write there ({err.strerror})"
                             ) from None
        self.path, self.what = path, what
        self._staging: Temp | None = None
        self._staged: dict[str, Path] = {}
        try:
            self.owned = read_manifest(path)
            Temp(path).remove()  # (sweeps the stale entries, and proves the folder writable)
        except BaseException:
            _unlock(path, self._lock)
            raise

    def holds(self, target: Path) -> bool:
        return _relative(target, self.path) is not None

    def stage(self, target: Path) -> Path:
        """Where to write ``target`` (inside this folder) until the commit."""
        rel = _relative(target, self.path)
        assert rel is not None and rel not in RESERVED, target
        if self._staging is None:
            self._staging = Temp(self.path, is_dir=True)
        tmp = self._staging.path / rel
        tmp.parent.mkdir(parents=True, exist_ok=True)
        self._staged[rel] = tmp
        return tmp

    def commit(self) -> None:
        """Moves the staged files into place, then removes the listed files this run did not
        write; the manifest lists the new files."""
        new, old = set(self._staged), self.owned
        for rel in sorted(new):
            self._check_free(rel, rel in old)
        if not new and not old:
            return
        with deferred_signals():
            _write_manifest(self.path, old | new, complete=False)
            for rel in sorted(new):
                self._move(rel)
            for rel in sorted(old - new):
                self._remove(rel)
            _write_manifest(self.path, new, complete=True)
        self.owned, self._staged = new, {}

    def _check_free(self, rel: str, owned: bool) -> None:
        """Before anything moves: ``rel`` can be written without replacing a file the tool
        does not own, and every folder on its way is one (not a file, nor a symbolic link,
        through which the file would land outside the folder)."""
        path = self.path
        for part in PurePosixPath(rel).parts[:-1]:
            path = path / part
            if path.is_symlink() or (os.path.lexists(path) and not path.is_dir()):
                kind = "a symbolic link" if path.is_symlink() else "not a folder"
                raise InputError(f"{self.what} {shown(self.path)}: {shown(path)} is {kind}; "
                                 "move it away or choose another folder")
        target = self.path / rel
        if target.is_dir() and not target.is_symlink():
            # (found now: the move would fail after the files before it had been replaced)
            raise InputError(f"{self.what} {shown(self.path)}: {shown(target)} is a folder; "
                             "move it away or choose another folder")
        if not owned and os.path.lexists(self.path / rel):
            raise InputError(
                f"{self.what} {shown(self.path)}: {shown(rel)} exists and was not written "
                f"there by cutin (the folder's {MANIFEST_NAME} does not list it); move it "
                "away or choose another folder")

    def _move(self, rel: str) -> None:
        target = self.path / rel
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self._staged[rel], target)
        except OSError as err:
            raise InputError(f"{shown(target)}: cannot write ({err.strerror})") from None

    def _remove(self, rel: str) -> None:
        target = _inside(self.path, rel)
        if target is None or (target.is_dir() and not target.is_symlink()):
            return  # (never through a link, never a folder)
        with suppress(FileNotFoundError):
            target.unlink()
        # Folders the old files left empty go too (never the claimed folder itself).
        parent = target.parent
        while parent != self.path:
            try:
                parent.rmdir()
            except OSError as err:
                if err.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOENT):
                    break
                raise
            parent = parent.parent

    def close(self) -> None:
        """Removes what was staged and not committed; releases the lock."""
        if self._staging is not None:
            self._staging.remove()
            self._staging = None
        _unlock(self.path, self._lock)


def _relative(target: Path, folder: Path) -> str | None:
    """``target`` relative to ``folder`` (POSIX form), or None if it is not inside."""
    rel = os.path.relpath(os.path.abspath(target), os.path.abspath(folder))
    if rel == "." or rel == ".." or rel.startswith(".." + os.sep):
        return None
    return PurePosixPath(Path(rel)).as_posix()


_CLAIMED: list[OutputFolder] = []
"""The folders the current command writes into."""


def claim(path: Path, what: str) -> None:
    """Claims ``path`` for the current command (see the module's documentation)."""
    if not any(os.path.abspath(f.path) == os.path.abspath(path) for f in _CLAIMED):
        _CLAIMED.append(OutputFolder(path, what))


def claimed_for(target: Path) -> OutputFolder | None:
    """The claimed folder ``target`` is written into, if any."""
    return next((f for f in _CLAIMED if f.holds(target)), None)


def commit_outputs() -> None:
    """Moves every claimed folder's staged files into place (the command succeeded)."""
    for folder in _CLAIMED:
        folder.commit()


@contextmanager
def command_outputs() -> Iterator[None]:
    """One command's output folders and temporary files: whatever happens in the block,
    what was not committed is removed and the folders' locks are released at its end."""
    try:
        yield
    finally:
        with deferred_signals():
            while _CLAIMED:
                _CLAIMED.pop().close()
            remove_own_temps()
