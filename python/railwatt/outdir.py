"""A results folder written whole or not at all, and what interrupted runs left beside it.

A write goes into a work folder beside the target, ``.<name>.writing-<host>-<pid>-<token>``,
which its process holds an ``flock`` on while it lives. The finished folder is put in place
in one step where the file system can: Linux's ``renameat2(RENAME_EXCHANGE)`` swaps it with
the old one, so the target name always holds complete results, the old or the new; the old
ones, now under the work name, are removed after. Where the file system cannot swap, the
old folder is first renamed to ``.<name>.old-<host>-<pid>-<token>`` and the new one then
into place: a kill between the two renames leaves no target and the old results in that
folder, and the next write (or ``railwatt run``) puts them back.

:func:`clean_beside` removes what dead processes left beside a target: a folder named so
whose process (a PID on this host) no longer runs, whose lock nobody holds, and which
holds railwatt result files only. Folders of the naming before owners were recorded
(``.<name>.writing-XXXXXXXX``, ``.<name>.old-XXXXXXXX``) count as dead once nothing in them
has changed for ``LEGACY_STALE_S``. Anything else (another host's folder, a folder with
other files, a symbolic link) is left alone. Cleaning and replacing hold an ``flock`` on
the parent folder, so runs writing to one target replace one after the other.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import re
import secrets
import socket
import stat
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from railwatt import schema

#: The files of a results folder; an existing folder is replaced only if it holds no others.
RESULT_FILES = ("summary.json", "network.json", "report.html") + tuple(
    f"{table}.{kind}" for table in schema.TABLES for kind in ("parquet", "csv")
)

#: A work folder of the naming without an owner counts as left by a dead run once nothing
#: in it has changed for this long (s): a write lasts seconds to minutes.
LEGACY_STALE_S = 3600.0

#: How long to wait for another run's cleaning or replacing beside the same target (s)
#: before going on without the parent folder's lock.
PARENT_LOCK_WAIT_S = 30.0

_KINDS = ("writing", "old")
# The host in a work folder's name, reduced to letters, digits and _ so that the name
# parses back unambiguously (the owner part has exactly two "-").
_HOST = re.sub(r"[^A-Za-z0-9_]", "_", socket.gethostname()) or "host"
_OWNER = re.compile(r"(?P<host>[A-Za-z0-9_]+)-(?P<pid>[0-9]+)-[0-9a-f]{8}")
# tempfile.mkdtemp's eight characters: the naming before owners were recorded.
_LEGACY = re.compile(r"[a-z0-9_]{8}")


class ResultsFolderWarning(UserWarning):
    """What railwatt removed or restored beside a results folder, or left there."""


@dataclass
class Leftover:
    """A work folder beside a target: ``kind`` ``writing`` or ``old``; ``pid`` its owner on
    ``host``, None for the naming without an owner."""

    path: Path
    kind: str
    host: str | None
    pid: int | None


def work_name(target: Path, kind: str) -> str:
    """A fresh work folder name for ``target`` owned by this process."""
    return f".{target.name}.{kind}-{_HOST}-{os.getpid()}-{secrets.token_hex(4)}"


def leftovers(target: Path) -> list[Leftover]:
    """The work folders beside ``target`` by name (alive or not), sorted by name."""
    found = []
    try:
        names = sorted(os.listdir(target.parent))
    except OSError:
        return []
    for name in names:
        for kind in _KINDS:
            prefix = f".{target.name}.{kind}-"
            if not name.startswith(prefix):
                continue
            owner = name[len(prefix) :]
            m = _OWNER.fullmatch(owner)
            if m:
                found.append(Leftover(target.parent / name, kind, m["host"], int(m["pid"])))
            elif _LEGACY.fullmatch(owner):
                found.append(Leftover(target.parent / name, kind, None, None))
    return found


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it runs, as another user
        return True
    except OSError:
        return True
    return True


def _real_dir(path: Path) -> bool:
    try:
        return stat.S_ISDIR(os.lstat(path).st_mode)
    except OSError:
        return False


def _locked(path: Path) -> bool:
    """Whether a live process holds the folder's lock (True when that cannot be told)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def _last_change_s(path: Path) -> float:
    """The latest change of the folder or anything in it (ctime: a rename counts too)."""
    latest = os.lstat(path).st_ctime
    with contextlib.suppress(OSError), os.scandir(path) as entries:
        for e in entries:
            st = e.stat(follow_symlinks=False)
            latest = max(latest, st.st_ctime, st.st_mtime)
    return latest


def is_dead(leftover: Leftover) -> bool:
    """Whether no live process can still be using the work folder."""
    if not _real_dir(leftover.path):
        return False
    if leftover.pid is None:
        try:
            return time.time() - _last_change_s(leftover.path) >= LEGACY_STALE_S
        except OSError:
            return False
    if leftover.host != _HOST or leftover.pid == os.getpid() or _pid_alive(leftover.pid):
        return False
    return not _locked(leftover.path)


def holds_results_only(path: Path) -> bool:
    """Whether the folder holds railwatt result files (regular files) and nothing else."""
    try:
        with os.scandir(path) as entries:
            return all(e.name in RESULT_FILES and e.is_file(follow_symlinks=False) for e in entries)
    except OSError:
        return False


def remove_results_folder(path: Path) -> bool:
    """Remove a folder of railwatt result files, file by file; False, with nothing removed,
    when it holds anything else (a file added meanwhile keeps the folder)."""
    if not _real_dir(path) or not holds_results_only(path):
        return False
    for name in os.listdir(path):
        if name in RESULT_FILES:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path / name)
    try:
        os.rmdir(path)
    except FileNotFoundError:
        pass
    except OSError:
        return False
    return True


def _size_text(path: Path) -> str:
    size = 0
    with contextlib.suppress(OSError), os.scandir(path) as entries:
        for e in entries:
            with contextlib.suppress(OSError):
                size += e.stat(follow_symlinks=False).st_size
    return f"{size / 1e6:.1f} MB" if size >= 100_000 else f"{size / 1e3:.0f} kB"


@contextlib.contextmanager
def parent_lock(parent: Path) -> Iterator[None]:
    """Hold an flock on the folder ``parent`` (waiting up to ``PARENT_LOCK_WAIT_S``); where
    it cannot be had, go on without it."""
    fd = None
    with contextlib.suppress(OSError):
        fd = os.open(parent, os.O_RDONLY | os.O_DIRECTORY)
    try:
        if fd is not None:
            deadline = time.monotonic() + PARENT_LOCK_WAIT_S
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        break
                    time.sleep(0.02)
                except OSError:
                    break
        yield
    finally:
        if fd is not None:
            os.close(fd)


def clean_beside(target: Path) -> list[str]:
    """Remove what dead runs left beside ``target`` and, when the target is missing, put
    the newest old results back in its place. Returns what was done, one sentence per
    folder, and warns (:class:`ResultsFolderWarning`) with the same."""
    target = Path(target).absolute()
    done: list[str] = []
    with parent_lock(target.parent):
        dead = [x for x in leftovers(target) if is_dead(x)]
        olds = [x for x in dead if x.kind == "old" and holds_results_only(x.path)]
        if olds and not os.path.lexists(target):
            newest = max(olds, key=lambda x: _last_change_s(x.path))
            with contextlib.suppress(OSError):
                os.rename(newest.path, target)
                dead.remove(newest)
                done.append(f"restored {target.name} from {newest.path.name}, where an interrupted run had moved it")
        for x in dead:
            size = _size_text(x.path)
            if remove_results_folder(x.path):
                done.append(f"removed {x.path.name} ({size}), left by an interrupted run")
            elif _real_dir(x.path):
                done.append(f"left {x.path.name} alone: it holds other files than railwatt results")
    if done:
        warnings.warn(f"beside {target}: " + "; ".join(done), ResultsFolderWarning, stacklevel=2)
    return done


# --------------------------------------------------------------------------- replacing

_AT_FDCWD = -100
_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
_UNSUPPORTED = {errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV}


class _NoExchange(Exception):
    """The system or file system cannot swap two folders in one step."""


def _libc_renameat2() -> object | None:
    try:
        return getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    except OSError:
        return None


_RENAMEAT2 = _libc_renameat2()


def _renameat2(src: Path, dst: Path, flags: int) -> None:
    """Linux renameat2; :class:`_NoExchange` where it or its flag is not available."""
    if _RENAMEAT2 is None:
        raise _NoExchange
    fn = _RENAMEAT2
    rc = fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), ctypes.c_uint(flags))  # type: ignore[operator]
    if rc != 0:
        err = ctypes.get_errno()
        if err in _UNSUPPORTED:
            raise _NoExchange
        raise OSError(err, os.strerror(err), str(src), None, str(dst))


def _place_by_exchange(new: Path, target: Path) -> bool:
    """Put ``new`` at ``target`` in one step; True when an old folder was swapped out to
    ``new``'s name."""
    for _ in range(5):  # another process may remove or create the target meanwhile
        try:
            _renameat2(new, target, _RENAME_NOREPLACE)
            return False
        except FileExistsError:
            pass
        try:
            _renameat2(new, target, _RENAME_EXCHANGE)
            return True
        except FileNotFoundError:
            continue
    raise OSError(errno.EBUSY, f"{target}: keeps changing while the results are put in place")


def _place_by_renames(new: Path, target: Path) -> None:
    """Move the old ``target`` aside, then ``new`` into place (the old one put back if
    that fails), then remove the old one."""
    if not os.path.lexists(target):
        os.rename(new, target)
        return
    old = target.parent / work_name(target, "old")
    os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        os.rename(old, target)
        raise
    _remove_replaced(old)


def _remove_replaced(old: Path) -> None:
    """Remove what was at the target before: a results folder, or a symbolic link (only
    the link: what it points to stays)."""
    if os.path.islink(old):
        os.unlink(old)
        return
    if not remove_results_folder(old):
        warnings.warn(
            f"the replaced results folder held other files than railwatt results; they are kept in {old}",
            ResultsFolderWarning,
            stacklevel=3,
        )


class WorkFolder:
    """A locked work folder beside ``target``, removed unless :meth:`put_in_place` put it
    at the target. Use as a context manager."""

    def __init__(self, target: Path) -> None:
        self.target = Path(target).absolute()
        self.path = self.target.parent / work_name(self.target, "writing")
        self._fd: int | None = None
        self._placed = False

    def __enter__(self) -> WorkFolder:
        os.mkdir(self.path)
        # Held until this process ends or the folder is placed: a cleaner never takes it.
        with contextlib.suppress(OSError):
            self._fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
            fcntl.flock(self._fd, fcntl.LOCK_EX)
        return self

    def put_in_place(self, check: Callable[[], None] | None = None) -> None:
        """Put the finished folder at the target; ``check()`` is called first, under the
        parent folder's lock, and may raise to refuse an existing target."""
        with parent_lock(self.target.parent):
            if check is not None:
                check()
            try:
                swapped = _place_by_exchange(self.path, self.target)
            except _NoExchange:
                _place_by_renames(self.path, self.target)
                swapped = False
            self._placed = True
            if swapped:
                # The old results are now under the work folder's name.
                _remove_replaced(self.path)

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None) -> None:
        try:
            if not self._placed:
                remove_results_folder(self.path)
        finally:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None
