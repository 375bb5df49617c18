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
  device and inode, a hard link included).

Inputs named ``-`` are standard input (:func:`read_input_bytes`). Refusals are
:class:`~meii_model.errors.InputError` (one line, exit 2), naming the option and the path.
"""

from __future__ import annotations

import os
import re
import stat
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path

from meii_model.errors import InputError, OutputClosed

STDIO = "-"
#: The tag in the name of every temporary file or folder this tool makes.
TEMP_TAG = ".meii-tmp-"
_STALE = re.compile(r"\.meii-tmp-(\d+)-")


def is_stdio(path) -> bool:
    """Whether ``path`` names standard input or output (``-``)."""
    return path is not None and str(path) == STDIO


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
    return True


def temp_prefix(name: str) -> str:
    """The prefix of this process's temporary files for the target ``name``."""
    return f".{name}{TEMP_TAG}{os.getpid()}-"


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _describe(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_output(
    path, option: str = "output", inputs: Iterable = (), suffix: str | None = None
) -> Path:
    """Refuse a file to write before any work is done (see the module docstring): its
    folder must exist, the target must be absent or a regular file (not a symbolic link),
    must not be one of ``inputs`` and, when ``suffix`` is given, must end with it. ``-`` is
    standard output and passes."""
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
            raise InputError(f"{where}: is {_describe(info.st_mode)}, not a regular file; "
                             "not replacing it")  # fmt: skip
    _check_not_input(path, info, where, inputs)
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


def remove_stale_temporaries(folder: Path, name: str) -> list[Path]:
    """Remove the temporary files ``.<name>.meii-tmp-<pid>-*`` in ``folder`` whose process
    is no longer running (left by a killed run); return them."""
    removed = []
    try:
        entries = list(os.scandir(folder))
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
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            pass
    return removed


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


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
    return Path(STDIO)


def atomic_write(
    path: str | Path, data: bytes | Iterable[bytes], option: str = "output",
    inputs: Iterable = (), mode: int = 0o644,
) -> Path:  # fmt: skip
    """Write ``data`` (bytes, or an iterable of byte chunks) to ``path`` atomically.

    ``path`` is checked by :func:`check_output` (also against ``inputs``), the bytes go to a
    temporary file beside it, are fsynced, and the file is renamed into place only when
    complete (the target checked again just before); on any failure it is removed. An
    unwritable destination is an :class:`InputError` naming ``option`` and the path.
    ``-`` writes to standard output.
    """
    inputs = tuple(inputs)
    path = check_output(path, option, inputs)
    if is_stdio(path):
        return _to_stdout(data, option)
    remove_stale_temporaries(path.parent, path.name)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=temp_prefix(path.name), suffix="")
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write there ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            for chunk in _chunks(data):
                fh.write(chunk)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        check_output(path, option, inputs)  # nothing may have appeared there meanwhile
        os.replace(tmp, path)  # rename(2): replaces the name, never writes through it
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise InputError(f"{option} {path}: cannot write there ({exc.strerror})") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)
    return path


def read_input_bytes(path, where: str, limit: int | None = None) -> bytes:
    """The bytes of an input file (``-``: standard input). Only a regular file is read (a
    FIFO or a device would hang or never end); ``limit`` caps the size in bytes."""
    if is_stdio(path):
        data = sys.stdin.buffer.read() if limit is None else sys.stdin.buffer.read(limit + 1)
    else:
        with open_regular(path, where) as fh:
            data = fh.read() if limit is None else fh.read(limit + 1)
    if limit is not None and len(data) > limit:
        raise InputError(f"{where}: larger than {limit} bytes; not a file this tool reads")
    return data


def open_regular(path, where: str):
    """``path`` opened for binary reading, if it is a regular file (InputError otherwise:
    not found, a folder, a FIFO, a device). Opened without blocking, so that a FIFO is
    refused instead of waited on."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{where}: is a folder, not a file") from None
    except OSError as exc:
        raise InputError(f"{where}: cannot read it ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputError(f"{where}: is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise InputError(f"{where}: is {_describe(info.st_mode)}, not a regular file")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb")


__all__ = [
    "STDIO", "TEMP_TAG", "atomic_write", "check_output", "is_stdio", "open_regular",
    "pid_alive", "read_input_bytes", "remove_stale_temporaries", "temp_prefix",
]  # fmt: skip
