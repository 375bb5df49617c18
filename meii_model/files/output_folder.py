"""Putting a finished build folder in place without destroying anything the tool did not write.

A build into ``--out DIR`` (the folder ``P/N``) works like this (:func:`build_into`):

1. it takes the lock ``P/.N.meii-lock`` (``flock``, released by the kernel when the process
   dies), so that two builds into one folder cannot both win: the second is refused at once.
   The lock file is created with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (never a file that was
   there: a hard link or a symbolic link put at its name is refused, not written into); one
   a killed run left is recognised (no holder, a dead pid inside) and replaced;
2. under the lock it recovers from a run that was killed (:func:`recover`): a backup
   ``P/.N.meii-old-<pid>`` is put back when ``DIR`` is missing (a kill between the two final
   renames) or removed when ``DIR`` is there (a kill before the backup was deleted), and
   work folders ``P/.N.meii-tmp-<pid>-*`` of processes that are no longer running are
   removed, when they carry the marker file ``.meii-model-work`` or hold nothing but a
   complete build;
3. an existing ``DIR`` may be replaced (``force``) only when it is empty, or a meii-model
   build holding nothing but what its manifest lists (and the ``validation.json`` that
   ``meii-model validate`` writes); otherwise the build is refused, naming the unexpected
   files (:func:`unexpected_entries`);
4. the files are written into a fresh work folder ``P/.N.meii-tmp-<pid>-*``;
5. the check of step 3 is made again, then the old build is renamed to its backup, checked
   once more where nobody else looks, and the work folder renamed to ``DIR`` with
   ``renameat2(RENAME_NOREPLACE)`` (a check-then-rename under the lock where the system
   lacks it): a folder that appeared at ``DIR`` meanwhile is never replaced;
6. the backup is deleted and the lock released.

A kill at any moment leaves the old build or the new one in place, or the old one in its
backup, which the next run restores: ``tests/hostile/test_kill.py`` kills a build at each
step. :data:`checkpoint_hook` lets those tests stop the process at a named step.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from meii_model.errors import InputError
from meii_model.files.output import TEMP_TAG, pid_alive, temp_prefix

MANIFEST_NAME = "manifest.json"
#: Files a build folder may hold beside those its manifest lists: what validate writes.
TOOL_EXTRAS = frozenset({"validation.json"})
WORK_MARKER = ".meii-model-work"
LOCK_TAG = ".meii-lock"
OLD_TAG = ".meii-old-"
#: The most unexpected names a refusal lists.
SHOWN = 5
#: A manifest larger than this is not one this tool wrote.
MANIFEST_LIMIT = 16 << 20



@dataclass(frozen=True)
class OutputKind:
    """What kind of output folder a command writes, for the checks of this module: its
    ``noun`` in messages, the ``record`` file that says this tool wrote it, and ``listed``:
    folder -> the relative paths that record lists (with itself), or None when the folder
    holds no record this tool wrote. A build's record is its manifest (:data:`BUILD`)."""

    noun: str
    record: str
    listed: Callable[[Path], set[str] | None]


#: Called with the name of each step of a build's final stage (tests stop the process there).
checkpoint_hook: Callable[[str], None] | None = None


def checkpoint(step: str) -> None:
    if checkpoint_hook is not None:
        checkpoint_hook(step)


# --------------------------------------------------------------------------------------
# What a build folder holds.


def _listed_paths(folder: Path) -> set[str] | None:
    """The relative paths a folder's manifest lists (with the manifest), or None when the
    folder holds no manifest this tool wrote."""
    from meii_model.files.reading import read_regular

    try:
        raw = read_regular(folder / MANIFEST_NAME, MANIFEST_NAME, limit=MANIFEST_LIMIT,
                           follow=False)  # fmt: skip
        data = json.loads(raw.decode("utf-8"))
    except (InputError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or data.get("tool") != "meii-model":
        return None
    files = data.get("files")
    if not isinstance(files, dict):
        return None
    listed = {MANIFEST_NAME}
    for entry in files.values():
        if not isinstance(entry, dict) or not isinstance(entry.get("path"), str):
            return None
        listed.add(entry["path"])
    return listed


#: A build folder: ``meii-model build``'s output, its manifest the record.
BUILD = OutputKind("build", MANIFEST_NAME, _listed_paths)


def _entries(folder: Path) -> Iterator[tuple[str, bool]]:
    """Every entry below ``folder`` as (relative posix path, is a plain folder); symbolic
    links are entries, never followed."""
    for root, dirs, files in os.walk(folder, followlinks=False):
        base = Path(root).relative_to(folder)
        for name in list(dirs):
            full = Path(root) / name
            if full.is_symlink():
                dirs.remove(name)
                yield (base / name).as_posix(), False
            else:
                yield (base / name).as_posix(), True
        for name in files:
            yield (base / name).as_posix(), False


def unexpected_entries(folder: Path, extras: frozenset[str] = TOOL_EXTRAS,
                       kind: OutputKind = BUILD) -> list[str] | None:  # fmt: skip
    """What in ``folder`` this tool did not write: None when the folder is not a meii-model
    build (``kind``) at all (no record of this tool, and not empty), else the sorted entries
    that its record does not list (empty: the folder may be replaced)."""
    listed = kind.listed(folder)
    if listed is None:
        return None if any(os.scandir(folder)) else []
    allowed = listed | extras
    parents = {str(Path(p).parent.as_posix()) for p in listed}
    unexpected = []
    for relative, is_folder in _entries(folder):
        if is_folder:
            if relative not in parents and not any(p.startswith(relative + "/") for p in parents):
                unexpected.append(relative + "/")
        elif relative not in allowed or not os.path.isfile(folder / relative) or (
            os.path.islink(folder / relative)
        ):
            unexpected.append(relative)
    return sorted(unexpected)


def check_target(target: Path, force: bool, kind: OutputKind = BUILD) -> None:
    """An existing ``--out`` may be replaced (with ``force``) only when it is an empty folder
    or a previous ``kind`` output holding nothing but its files (:func:`check_replaceable`):
    ``--out ~ --force`` must not delete a home folder, nor a build a file the user added."""
    if not target.name:
        raise InputError(f"--out {target}: not a folder that a {kind.noun} can be moved into")
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise InputError(f"--out {target}: exists and is not a folder; choose another path")
    if not target.exists():
        return
    if not force:
        raise InputError(f"--out {target}: already exists; pass --force to replace it")
    check_replaceable(target, "--out", kind)


def check_replaceable(target: Path, option: str = "--out", kind: OutputKind = BUILD) -> None:
    """Refuse to replace ``target`` unless it is empty or a ``kind`` output holding only its
    files."""
    unexpected = unexpected_entries(target, kind=kind)
    if unexpected is None:
        raise InputError(
            f"{option} {target}: exists and is not a meii-model {kind.noun} (no {kind.record} "
            "written by this tool); not replacing it, even with --force"
        )
    if unexpected:
        shown = ", ".join(unexpected[:SHOWN])
        more = f" and {len(unexpected) - SHOWN} more" if len(unexpected) > SHOWN else ""
        raise InputError(
            f"{option} {target}: holds files its {kind.record} does not list ({shown}{more}); "
            "not replacing it, even with --force: move them out first"
        )


# --------------------------------------------------------------------------------------
# The lock and the recovery of a killed run.


@contextlib.contextmanager
def build_lock(target: Path, option: str = "--out", kind: OutputKind = BUILD) -> Iterator[None]:
    """Hold ``.<name>.meii-lock`` beside ``target`` for the whole build; refuse when another
    process holds it. The kernel releases the ``flock`` when the holder dies (kill -9
    included).

    The lock file is only ever created, with ``O_CREAT | O_EXCL | O_NOFOLLOW`` in a
    descriptor of the folder: no existing file is written into (a hard link to someone's
    file, a symbolic link). One left by a killed run (no process holds it, it holds the pid
    of a process that is gone) is removed and created anew; any other file of that name is
    refused, naming it."""
    import fcntl

    path = target.parent / f".{target.name}{LOCK_TAG}"
    try:
        dir_fd = os.open(target.parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as exc:
        raise InputError(f"{option} {target}: cannot lock {path} ({exc.strerror})") from None
    try:
        fd = _take_lock(dir_fd, path, target, option, kind, fcntl)
        try:
            os.write(fd, f"{os.getpid()}\n".encode())
            yield
        finally:
            with contextlib.suppress(OSError):
                if _same_file(os.fstat(fd), os.lstat(path.name, dir_fd=dir_fd)):
                    os.unlink(path.name, dir_fd=dir_fd)
            os.close(fd)
    finally:
        os.close(dir_fd)


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


_CREATE = os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
#: A lock file this tool left holds its pid and a line end: a few bytes.
_LOCK_BYTES = 32


def _take_lock(dir_fd: int, path: Path, target: Path, option: str, kind: OutputKind,
               fcntl) -> int:  # fmt: skip
    """The descriptor of a lock file this process created and holds (see build_lock)."""
    name = path.name
    for _ in range(5):
        try:
            fd = os.open(name, _CREATE, 0o644, dir_fd=dir_fd)
        except FileExistsError:
            _remove_stale_lock(dir_fd, path, target, option, kind, fcntl)
            continue
        except OSError as exc:
            raise InputError(f"{option} {target}: cannot lock {path} ({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)  # another run created it after ours was removed: it holds it
            raise _busy(option, target, kind, path) from None
        try:
            if _same_file(os.fstat(fd), os.lstat(name, dir_fd=dir_fd)):
                return fd
        except OSError:
            pass
        os.close(fd)  # removed (as stale) by another run between our create and flock
    raise InputError(f"{option} {target}: cannot take the lock {path}")  # pragma: no cover


def _busy(option: str, target: Path, kind: OutputKind, path: Path) -> InputError:
    return InputError(f"{option} {target}: another meii-model {kind.noun} into it is running "
                      f"(it holds {path.name}); try again when it has finished")  # fmt: skip


def _remove_stale_lock(dir_fd: int, path: Path, target: Path, option: str, kind: OutputKind,
                       fcntl) -> None:  # fmt: skip
    """Remove the lock file at ``path`` if a killed run left it; refuse otherwise."""
    foreign = InputError(f"{option} {target}: {path} exists and is not a lock this tool "
                         "left (a link, or not its content); not touching it: remove it if "
                         "it is not yours")  # fmt: skip
    try:
        fd = os.open(path.name, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0)
                     | getattr(os, "O_NONBLOCK", 0), dir_fd=dir_fd)  # fmt: skip
    except FileNotFoundError:
        return  # gone meanwhile: create it again
    except OSError:
        raise foreign from None  # a symbolic link (ELOOP) or unreadable
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_nlink != 1 or info.st_size > _LOCK_BYTES:
            raise foreign
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            raise _busy(option, target, kind, path) from None
        content = os.read(fd, _LOCK_BYTES + 1).decode("ascii", "replace").strip()
        if content and (not content.isdigit() or pid_alive(int(content))):
            raise foreign
        with contextlib.suppress(FileNotFoundError):
            if _same_file(info, os.lstat(path.name, dir_fd=dir_fd)):
                os.unlink(path.name, dir_fd=dir_fd)
    finally:
        os.close(fd)


def _pid_of(name: str, tag: str) -> int | None:
    rest = name.partition(tag)[2]
    digits = rest.split("-", 1)[0]
    return int(digits) if digits.isdigit() else None


def recover(target: Path, kind: OutputKind = BUILD) -> list[str]:
    """Repair what a killed build into ``target`` left (call it under :func:`build_lock`);
    return what was done, one phrase each."""
    done: list[str] = []
    parent, name = target.parent, target.name
    try:
        entries = sorted(os.scandir(parent), key=lambda e: e.name)
    except OSError:
        return done
    for entry in entries:
        if not entry.is_dir(follow_symlinks=False):
            continue
        if entry.name.startswith(f".{name}{OLD_TAG}"):
            pid = _pid_of(entry.name, OLD_TAG)
            if pid is None or pid_alive(pid):
                continue
            backup = Path(entry.path)
            if not os.path.lexists(target):
                if _rename_noreplace(backup, target):
                    done.append(f"restored the previous build from {backup.name}")
            elif unexpected_entries(backup, kind=kind) == []:
                shutil.rmtree(backup, ignore_errors=True)
                done.append(f"removed the backup {backup.name}")
        elif entry.name.startswith(f".{name}{TEMP_TAG}"):
            pid = _pid_of(entry.name, TEMP_TAG)
            work = Path(entry.path)
            if pid is None or pid_alive(pid):
                continue
            if (work / WORK_MARKER).is_file() or unexpected_entries(work, kind=kind) == []:
                shutil.rmtree(work, ignore_errors=True)
                done.append(f"removed the unfinished build {work.name}")
    return done


# --------------------------------------------------------------------------------------
# Renames that never replace.


def _renameat2():
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        function = libc.renameat2
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                         ctypes.c_uint]  # fmt: skip
    function.restype = ctypes.c_int
    return function


_RENAMEAT2 = _renameat2()
_AT_FDCWD = -100
_RENAME_NOREPLACE = 1


def _rename_noreplace(source: Path, dest: Path) -> bool:
    """Rename ``source`` to ``dest`` only if ``dest`` does not exist; False when it does."""
    if _RENAMEAT2 is not None:
        result = _RENAMEAT2(_AT_FDCWD, os.fsencode(source), _AT_FDCWD, os.fsencode(dest),
                            _RENAME_NOREPLACE)  # fmt: skip
        if result == 0:
            return True
        code = ctypes.get_errno()
        if code == errno.EEXIST:
            return False
        if code not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
            raise OSError(code, os.strerror(code), str(dest))
    if os.path.lexists(dest):  # under the build lock: no other build can slip in
        return False
    os.rename(source, dest)
    return True


# --------------------------------------------------------------------------------------
# The work folder and the final move.


def new_work_folder(target: Path, option: str = "--out") -> Path:
    """A fresh, marked work folder beside ``target``, with the permissions of a plain
    folder (mkdtemp makes it private)."""
    try:
        work = Path(tempfile.mkdtemp(dir=target.parent, prefix=temp_prefix(target.name)))
    except OSError as exc:
        raise InputError(
            f"{option} {target}: cannot write into {target.parent} ({exc.strerror})"
        ) from None
    try:
        mask = os.umask(0o022)
        os.umask(mask)
        work.chmod(0o777 & ~mask)
        (work / WORK_MARKER).write_bytes(f"{os.getpid()}\n".encode())
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return work


def _fsync_tree(folder: Path) -> None:
    for root, _dirs, files in os.walk(folder):
        for name in [*files, "."]:
            with contextlib.suppress(OSError):
                fd = os.open(Path(root) / name, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)


def move_into_place(work: Path, target: Path, replace: bool, option: str = "--out",
                    kind: OutputKind = BUILD) -> None:  # fmt: skip
    """Replace ``target`` by ``work`` (call it under :func:`build_lock`): see the module
    docstring, steps 5 and 6. ``replace``: an existing target may be replaced."""
    _fsync_tree(work)
    checkpoint("before-unmark")
    (work / WORK_MARKER).unlink()
    checkpoint("unmarked")
    if os.path.lexists(target):
        if not replace:
            raise InputError(f"{option} {target}: appeared while building; not replacing it "
                             f"(pass --force to replace a previous {kind.noun})")  # fmt: skip
        if os.path.islink(target) or not os.path.isdir(target):
            raise InputError(f"{option} {target}: is no longer a folder; not replacing it")
        check_replaceable(target, option, kind)
        backup = target.parent / f".{target.name}{OLD_TAG}{os.getpid()}"
        if not _rename_noreplace(target, backup):
            raise InputError(f"{option} {target}: the backup name {backup.name} is taken")
        checkpoint("old-moved-aside")
        try:
            check_replaceable(backup, option, kind)  # a file added in the last instant stays
            if not _rename_noreplace(work, target):
                raise InputError(f"{option} {target}: appeared while building; not "
                                 "replacing it")  # fmt: skip
        except BaseException:
            _rename_noreplace(backup, target)
            raise
        checkpoint("new-in-place")
        shutil.rmtree(backup, ignore_errors=True)
        checkpoint("backup-removed")
        return
    if not _rename_noreplace(work, target):
        raise InputError(f"{option} {target}: appeared while building; not replacing it")
    checkpoint("new-in-place")



def report_files(folder: Path, report: str, tool: str, limit: int) -> set[str] | None:
    """The relative paths a tool's report in ``folder`` lists (its ``files``, and the report
    itself), or None when the folder holds no report ``tool`` wrote: read as a regular file
    of at most ``limit`` bytes, never through a link."""
    import json

    from meii_model.files.reading import read_regular

    try:
        raw = read_regular(Path(folder) / report, report, limit=limit, follow=False)
        data = json.loads(raw.decode("utf-8"))
    except (InputError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or data.get("tool") != tool:
        return None
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return {*files, report}


__all__ = [
    "BUILD", "WORK_MARKER", "OutputKind", "build_lock", "check_replaceable", "checkpoint",
    "move_into_place", "new_work_folder", "recover", "report_files", "unexpected_entries",
]  # fmt: skip
