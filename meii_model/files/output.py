"""Writing files so that nothing half-written is ever left under the final name, and nothing
the tool did not mean to write is touched.

Every output of every command goes through :func:`atomic_write` (checked early, before any
work, with :func:`check_output`):

- ``-`` is standard output (closed by its reader: :class:`~meii_model.errors.OutputClosed`);
- the bytes go to a temporary file beside the target, named ``.<name>.meii-tmp-<pid>-<random>``,
  are flushed to disk (fsync) and renamed into place only when complete; on any failure the
  temporary file is removed, and one left by a killed run (its pid no longer running) is
  removed by the next write of the same name;
- the target must be absent or a regular file: a symbolic link (never followed), a device, a
  FIFO, a socket or a folder is refused;
- the target must not be one of the command's inputs (same resolved path, or the same file by
  device and inode, a hard link included), nor lie inside one of its input folders (a build
  given as ``--model`` or ``DIR``, a coupled folder): an input folder is never written into;
- the target's folder is opened once, and the temporary file is created in it through that
  descriptor with ``O_CREAT | O_EXCL | O_NOFOLLOW`` and renamed there: nothing is ever
  written into a file that was there before, nor through a link put in its place.

Inputs named ``-`` are standard input (:func:`read_input_bytes`; reading is
:mod:`meii_model.files.reading`'s). Refusals are
:class:`~meii_model.errors.InputError` (one line, exit 2), naming the option and the path.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
import sys
from collections.abc import Iterable
from pathlib import Path

from meii_model.errors import InputError, OutputClosed
from meii_model.files.reading import STDIO, describe, is_stdio, open_folder, open_regular
from meii_model.files.reading import read_input as _read_input

#: The tag in the name of every temporary file or folder this tool makes.
TEMP_TAG = ".meii-tmp-"
_STALE = re.compile(r"\.meii-tmp-(\d+)-")
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (a pid of another user counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OverflowError:  # beyond any pid the system can have
        return False
    return True


def temp_prefix(name: str) -> str:
    """The prefix of this process's temporary files for the target ``name``."""
    return f".{name}{TEMP_TAG}{os.getpid()}-"


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def inside_folder(path, folder) -> bool:
    """Whether ``path`` (existing or not) resolves to a place inside ``folder`` (or is it)."""
    target = Path(os.path.realpath(Path(path).parent)) / Path(path).name
    return target.is_relative_to(Path(os.path.realpath(folder)))


def check_output(
    path, option: str = "output", inputs: Iterable = (), suffix: str | None = None,
    folders: Iterable = (),
) -> Path:  # fmt: skip
    """Refuse a file to write before any work is done (see the module docstring): its
    folder must exist, the target must be absent or a regular file (not a symbolic link),
    must not be one of ``inputs`` nor lie inside one of the input ``folders`` and, when
    ``suffix`` is given, must end with it. ``-`` is standard output and passes."""
    if is_stdio(path):
        return Path(STDIO)
    path = Path(path)
    where = f"{option} {path}"
    if not path.name or path.name in (".", ".."):
        raise InputError(f"{where}: not a file name")
    if suffix is not None and path.suffix.lower() != suffix:
        raise InputError(f"{where}: expected a {suffix} file name")
    try:
        parent = os.stat(path.parent)
    except OSError:
        raise InputError(f"{where}: the folder {path.parent} does not exist") from None
    if not stat.S_ISDIR(parent.st_mode):
        raise InputError(f"{where}: the folder {path.parent} does not exist")
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise InputError(f"{where}: cannot write there ({exc.strerror})") from None
    if info is not None:
        if stat.S_ISLNK(info.st_mode):
            raise InputError(f"{where}: is a symbolic link; not writing through it")
        if stat.S_ISDIR(info.st_mode):
            raise InputError(f"{where}: is a folder; give the file to write")
        if not stat.S_ISREG(info.st_mode):
            raise InputError(f"{where}: is {describe(info.st_mode)}, not a regular file; "
                             "not replacing it")  # fmt: skip
    _check_not_input(path, info, where, inputs)
    for folder in folders:
        if folder is not None and not is_stdio(folder) and inside_folder(path, folder):
            raise InputError(f"{where}: inside the input folder {folder}; an input folder is "
                             "never written into: write the output elsewhere")  # fmt: skip
    return path


def _check_not_input(path: Path, info, where: str, inputs: Iterable) -> None:
    resolved = Path(os.path.realpath(path))
    for source in inputs:
        if source is None or is_stdio(source):
            continue
        source = Path(source)
        same = Path(os.path.realpath(source)) == resolved
        if not same and info is not None:
            try:
                same = _same_file(os.stat(source), info)
            except OSError:
                same = False
        if same:
            raise InputError(f"{where}: is the input {source}; write the output elsewhere")


def remove_stale_temporaries(folder: Path, name: str, dir_fd: int | None = None) -> list[Path]:
    """Remove the temporary files ``.<name>.meii-tmp-<pid>-*`` in ``folder`` (or the folder
    open as ``dir_fd``) whose process is no longer running (left by a killed run), regular
    files only; return them."""
    removed = []
    try:
        entries = list(os.scandir(folder if dir_fd is None else dir_fd))
    except OSError:
        return removed
    prefix = f".{name}{TEMP_TAG}"
    for entry in entries:
        if not entry.name.startswith(prefix):
            continue
        match = _STALE.match(entry.name[len(name) + 1 :])
        if match is None or pid_alive(int(match.group(1))):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                if dir_fd is None:
                    os.unlink(entry.path)
                else:
                    os.unlink(entry.name, dir_fd=dir_fd)
                removed.append(Path(folder) / entry.name)
        except OSError:
            pass
    return removed


def create_temporary(dir_fd: int, name: str, mode: int = 0o600) -> tuple[int, str]:
    """A new temporary file for the target ``name`` in the folder ``dir_fd``: (descriptor,
    its name), created with ``O_CREAT | O_EXCL | O_NOFOLLOW`` (never a file or a link that
    was there before)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        temp = temp_prefix(name) + secrets.token_hex(4)
        try:
            return os.open(temp, flags, mode, dir_fd=dir_fd), temp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name for {name}")  # pragma: no cover


def _chunks(data: bytes | Iterable[bytes]) -> Iterable[bytes]:
    if isinstance(data, bytes | bytearray | memoryview):
        return (data,)
    return data


def _to_stdout(data: bytes | Iterable[bytes], option: str) -> Path:
    out = sys.stdout.buffer
    try:
        for chunk in _chunks(data):
            out.write(chunk)
        out.flush()
    except BrokenPipeError:
        raise OutputClosed(f"{option} -: standard output was closed") from None
    except OSError as exc:
        raise InputError(f"{option} -: cannot write to standard output "
                         f"({exc.strerror})") from None  # fmt: skip
    return Path(STDIO)


def atomic_write(
    path: str | Path, data: bytes | Iterable[bytes], option: str = "output",
    inputs: Iterable = (), mode: int = 0o644, folders: Iterable = (),
) -> Path:  # fmt: skip
    """Write ``data`` (bytes, or an iterable of byte chunks) to ``path`` atomically.

    ``path`` is checked by :func:`check_output` (against ``inputs`` and the input
    ``folders`` too), the bytes go to a new temporary file beside it (:func:`create_temporary`,
    in the folder's descriptor), are fsynced, and the file is renamed into place only when
    complete (the target checked again just before); on any failure, an interruption
    included, it is removed. An unwritable destination is an :class:`InputError` naming
    ``option`` and the path. ``-`` writes to standard output.
    """
    inputs, folders = tuple(inputs), tuple(folders)
    path = check_output(path, option, inputs, folders=folders)
    if is_stdio(path):
        return _to_stdout(data, option)
    try:
        dir_fd = open_folder(path.parent, f"{option} {path}")
    except InputError:
        raise InputError(f"{option} {path}: the folder {path.parent} does not exist") from None
    def check() -> None:
        check_output(path, option, inputs, folders=folders)

    try:
        _write_in(dir_fd, path, data, option, check, mode)
    finally:
        os.close(dir_fd)
    return path


def check_in_folder(dir_fd: int, name: str, where: str) -> bool:
    """Refuse the target ``name`` of the folder open as ``dir_fd`` unless it is absent or a
    regular file (a symbolic link is never followed); whether it exists."""
    try:
        info = os.lstat(name, dir_fd=dir_fd)
    except FileNotFoundError:
        return False
    except OSError as exc:
        raise InputError(f"{where}: cannot write there ({exc.strerror})") from None
    if stat.S_ISLNK(info.st_mode):
        raise InputError(f"{where}: is a symbolic link; not writing through it")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{where}: is {describe(info.st_mode)}, not a regular file; not "
                         "replacing it")  # fmt: skip
    return True


def write_in_folder(dir_fd: int, folder: Path, name: str, data: bytes | Iterable[bytes],
                    option: str = "output", mode: int = 0o644) -> Path:  # fmt: skip
    """:func:`atomic_write` of ``name`` into the folder open as ``dir_fd`` (``folder`` is its
    path, for messages): for a folder the command opened itself without following links
    (``meii-model meshes``' arm folders), so that nothing is written through a link put in
    its place. The target is checked through the descriptor (:func:`check_in_folder`)."""
    path = Path(folder) / name
    where = f"{option} {path}"

    def check() -> None:
        check_in_folder(dir_fd, name, where)

    check()
    _write_in(dir_fd, path, data, option, check, mode)
    return path


def _write_in(dir_fd: int, path: Path, data, option: str, check, mode: int) -> None:
    """Write through a new temporary file in ``dir_fd``, ``check()`` the target again, and
    rename the temporary to ``path.name`` there."""
    remove_stale_temporaries(path.parent, path.name, dir_fd)
    try:
        fd, tmp = create_temporary(dir_fd, path.name)
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write there ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            for chunk in _chunks(data):
                fh.write(chunk)
            fh.flush()
            os.fchmod(fh.fileno(), mode)
            os.fsync(fh.fileno())
        check()  # nothing appeared meanwhile
        # rename(2) within the folder's descriptor: replaces the name, never writes through it
        os.replace(tmp, path.name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except OSError as exc:
        _unlink_quietly(tmp, dir_fd)
        raise InputError(f"{option} {path}: cannot write there ({exc.strerror})") from None
    except BaseException:
        _unlink_quietly(tmp, dir_fd)
        raise
    with contextlib.suppress(OSError):
        os.fsync(dir_fd)


def _unlink_quietly(name: str, dir_fd: int) -> None:
    with contextlib.suppress(OSError):
        os.unlink(name, dir_fd=dir_fd)


def read_input_bytes(path, where: str, limit: int | None = None) -> bytes:
    """The bytes of an input file (``-``: standard input; a regular file only, at most
    ``limit`` bytes): :func:`meii_model.files.reading.read_input`."""
    return _read_input(path, where, limit=limit)


__all__ = [
    "STDIO", "TEMP_TAG", "atomic_write", "check_in_folder", "check_output", "create_temporary",
    "inside_folder", "is_stdio", "open_regular", "pid_alive", "read_input_bytes",
    "remove_stale_temporaries", "temp_prefix", "write_in_folder",
]  # fmt: skip
