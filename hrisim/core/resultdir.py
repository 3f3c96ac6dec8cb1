"""Result directories that are never lost: built aside, swapped in atomically, under a lock.

A result ``DIR`` is built in ``.DIR.partial-*`` next to it and exchanged with the old one in
one ``renameat2(RENAME_EXCHANGE)`` where the filesystem has it (else two renames). A lock
file ``.DIR.lock`` (``flock``, with the owner's pid) is held while a run writes ``DIR``: a
second run on it is refused, and whatever ``.DIR.partial-*`` or ``.DIR.old-*`` a dead run
left is recognised as stale (its lock is free) and removed by the next run in that folder.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import shutil
import tempfile
import time
from pathlib import Path


class OutputBusy(RuntimeError):
    """Another live process is writing the same result directory."""


class OutputLock:
    """An exclusive ``flock`` on ``.DIR.lock`` beside ``DIR`` (re-entrant in one process)."""

    _held: dict[Path, list] = {}  # lock path -> [fd, depth]

    def __init__(self, target: str | Path):
        target = Path(target).absolute()
        self.path = target.with_name(f".{target.name}.lock")

    def __enter__(self) -> OutputLock:
        if self.path in self._held:
            self._held[self.path][1] += 1
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise OutputBusy(f"{self.path.parent / self.path.name[1:-5]} is being "
                                 f"written by another hrisim run (pid {owner}); wait for it "
                                 "to finish or choose another --out") from None
            if self._still_there(fd):
                break
            os.close(fd)  # its owner removed it as we opened it: take the new one
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._held[self.path] = [fd, 1]
        return self

    def _still_there(self, fd: int) -> bool:
        try:
            return os.stat(self.path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            return False

    def __exit__(self, *exc) -> None:
        entry = self._held[self.path]
        entry[1] -= 1
        if not entry[1]:
            del self._held[self.path]
            os.unlink(self.path)  # while still locked: a waiting opener sees it go
            os.close(entry[0])  # releases the flock


def remove_stale(parent: Path) -> None:
    """Remove the partial and old directories that dead runs left in ``parent``."""
    if not parent.is_dir():
        return
    names = {path.name[1:].rsplit(".", 1)[0] for pattern in (".*.partial-*", ".*.old-*")
             for path in parent.glob(pattern)}
    for name in names:
        leftovers = [*parent.glob(f".{name}.partial-*"), *parent.glob(f".{name}.old-*")]
        try:
            with OutputLock(parent / name):
                for path in leftovers:
                    if ".old-" in path.name and not (parent / name).exists():
                        os.replace(path, parent / name)  # killed between the two renames
                    else:
                        shutil.rmtree(path, ignore_errors=True)
        except OutputBusy:
            continue  # a live run: its directories are not stale


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically; False where the system or filesystem cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


class atomic_directory:
    """Build a directory under a temporary name; swap it into place only on success.

    A failed or interrupted run leaves no directory that looks complete, and the earlier
    result stays in place until the new one is whole.
    """

    def __init__(self, target: str | Path):
        self.target = Path(target)

    def __enter__(self) -> Path:
        self.lock = OutputLock(self.target).__enter__()
        try:
            parent = self.target.parent
            remove_stale(parent)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.partial-",
                                             dir=parent))
        except BaseException:
            self.lock.__exit__()
            raise
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is not None:
                shutil.rmtree(self.tmp, ignore_errors=True)
                return False
            self._swap_in()
        except BaseException:
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        finally:
            self.lock.__exit__()
        return False

    def _swap_in(self) -> None:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.tmp, 0o777 & ~umask)  # mkdtemp makes it private
        if self.target.exists() and _exchange(self.tmp, self.target):
            shutil.rmtree(self.tmp, ignore_errors=True)  # now the old result
        elif self.target.exists():
            old = self.target.with_name(f".{self.target.name}.old-{os.getpid()}")
            os.replace(self.target, old)
            os.replace(self.tmp, self.target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.tmp, self.target)


def holds_result(path: Path) -> bool:
    """Whether ``path`` holds a complete result (one whose run did not fail)."""
    import json

    try:
        return json.loads((path / "manifest.json").read_text()).get("status") != "failed"
    except FileNotFoundError:  # no manifest: anything but an empty folder is kept
        return path.exists() and (not path.is_dir() or any(path.iterdir()))
    except (OSError, ValueError, AttributeError):
        return True


def failure_directory(target: Path) -> Path:
    """Where a failed run's manifest goes: ``target`` itself unless it holds a complete
    result, else a sibling ``<name>-failed-<time>`` (which is kept)."""
    if not holds_result(target):
        return target
    stamp = time.strftime("%Y%m%dT%H%M%S")
    candidate = target.with_name(f"{target.name}-failed-{stamp}")
    return candidate if not candidate.exists() else \
        target.with_name(f"{candidate.name}-{os.getpid()}")
