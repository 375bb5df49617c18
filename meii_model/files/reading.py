"""Reading inputs that may come from someone else: regular files only, bounded, inside their
folder.

Every file a command reads is opened here, and each refusal is an
:class:`~meii_model.errors.InputError` giving the true reason in one line:

- only a regular file is read: a FIFO would hang, a device (``/dev/zero``) never end; the
  file is opened without blocking (a FIFO with no writer cannot stall the open) and checked
  on the open descriptor (:func:`open_regular`), so a name swapped after a check gains
  nothing;
- each kind of file has a size limit (:data:`LIMITS`), checked before it is read, and never
  more than the limit plus one byte is read, even from a file that grows or lies about its
  size;
- a file of an input folder (a build, a coupled folder) is opened component by component
  from a descriptor of the folder, each with ``O_NOFOLLOW`` (:func:`open_inside`): no
  symbolic link anywhere below the folder is followed, so nothing outside it is read;
- TOML (:func:`read_toml`): a UTF-8 byte-order mark is dropped, UTF-16 and binary files are
  refused by name, and nesting (tables, arrays and dotted keys alike) and the digits of a
  number are bounded before the parser sees the text (``tomllib`` is quadratic in the depth
  of a dotted key and raises on a 5,000-digit integer).

``-`` is standard input where a command accepts it (:func:`read_input`).

May import: ``meii_model.errors`` and the standard library.
"""

from __future__ import annotations

import errno
import os
import re
import stat
import sys
from pathlib import PurePosixPath

from meii_model.errors import InputError, shown

STDIO = "-"
_MB = 1 << 20
#: The largest file of each kind this tool reads (bytes): far beyond any it writes or needs,
#: far below what would strain memory. docs/reliability.md lists them.
LIMITS: dict[str, int] = {
    "subject file": 1 * _MB,  # --config: a few hundred bytes
    "coupling file": 1 * _MB,  # --coupling
    "manifest": 16 * _MB,  # a build's manifest.json: about 60 kB
    "coupling report": 16 * _MB,  # a coupled folder's coupling.json: about 20 kB
    "model file": 16 * _MB,  # a build's URDF, xacro, SRDF, .osim or MJCF: 20-200 kB
    "mesh": 64 * _MB,  # an STL mesh: the generated ones are 1-52 kB, a CAD export more
    "human model": 64 * _MB,  # --human: the Rajagopal-family models are 0.1-3 MB
}
#: The longest line of a CSV input (bytes): a recording's row is a few hundred bytes.
LINE_LIMIT = 64 << 10
#: The most digits one number of a TOML or JSON file may have: a double needs 17.
MAX_DIGITS = 40
#: The deepest nesting of a TOML file: tables, arrays, inline tables and dotted keys.
TOML_DEPTH = 16

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_DIRECTORY = getattr(os, "O_DIRECTORY", 0)


def is_stdio(path) -> bool:
    """Whether ``path`` names standard input or output (``-``)."""
    return path is not None and str(path) == STDIO


def describe(mode: int) -> str:
    """What a file of ``mode`` is, for a refusal: "a folder", "a FIFO", ..."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    return "not a regular file"


def _limit_text(limit: int) -> str:
    return f"{limit >> 20} MB" if limit >= _MB and limit % _MB == 0 else f"{limit} bytes"


def _checked_descriptor(fd: int, where: str, limit: int | None, kind: str | None):
    """The open descriptor ``fd`` as a binary file, when it is a regular file within
    ``limit`` bytes (closed and refused otherwise)."""
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            what = describe(info.st_mode)
            raise InputError(f"{where}: is {what}, not a regular file; only regular files "
                             "are read")  # fmt: skip
        if limit is not None and info.st_size > limit:
            raise InputError(f"{where}: {info.st_size} bytes, larger than any {kind or 'file'} "
                             f"this tool reads (at most {_limit_text(limit)})")  # fmt: skip
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb")


def _open_error(exc: OSError, where: str, follow: bool) -> InputError:
    if isinstance(exc, FileNotFoundError):
        return InputError(f"{where}: no such file")
    if isinstance(exc, IsADirectoryError):
        return InputError(f"{where}: is a folder, not a file")
    if exc.errno == errno.ELOOP and not follow:
        return InputError(f"{where}: is a symbolic link; files of an input folder are read "
                          "only from inside it, never through a link")  # fmt: skip
    if exc.errno == errno.ENOTDIR:
        return InputError(f"{where}: a part of the path is not a folder")
    return InputError(f"{where}: cannot read it ({exc.strerror})")


def open_regular(path, where: str, limit: int | None = None, kind: str | None = None,
                 follow: bool = True):  # fmt: skip
    """``path`` opened for binary reading, if it is a regular file of at most ``limit``
    bytes (``kind`` names the file in the message); InputError otherwise, with the true
    reason (no such file, a folder, a FIFO, a device, a socket, too large). ``follow``
    False: a symbolic link at ``path`` itself is refused."""
    flags = os.O_RDONLY | _NONBLOCK | (0 if follow else _NOFOLLOW)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise _open_error(exc, where, follow) from None
    return _checked_descriptor(fd, where, limit, kind)


def _read_all(fh, where: str, limit: int | None, kind: str | None) -> bytes:
    try:
        data = fh.read() if limit is None else fh.read(limit + 1)
    except OSError as exc:
        raise InputError(f"{where}: cannot read it ({exc.strerror})") from None
    if limit is not None and len(data) > limit:
        raise InputError(f"{where}: larger than any {kind or 'file'} this tool reads (at most "
                         f"{_limit_text(limit)})")  # fmt: skip
    return data


def read_regular(path, where: str, kind: str | None = None, limit: int | None = None,
                 follow: bool = True) -> bytes:  # fmt: skip
    """The bytes of a regular file (:func:`open_regular`), at most the limit of ``kind``
    (:data:`LIMITS`) or ``limit``."""
    limit = LIMITS[kind] if limit is None and kind is not None else limit
    with open_regular(path, where, limit, kind, follow) as fh:
        return _read_all(fh, where, limit, kind)


def read_input(path, where: str, kind: str | None = None, limit: int | None = None) -> bytes:
    """The bytes of an input file, ``-`` for standard input (read up to the limit plus one
    byte, so that an endless pipe is refused, not held)."""
    limit = LIMITS[kind] if limit is None and kind is not None else limit
    if is_stdio(path):
        return _read_all(sys.stdin.buffer, where, limit, kind)
    return read_regular(path, where, kind, limit)


def _parts(relative: str, where: str) -> tuple[str, ...]:
    pure = PurePosixPath(relative)
    if (not relative or pure.is_absolute() or ".." in pure.parts or "\0" in relative
            or "\\" in relative):  # fmt: skip
        raise InputError(f"{where}: {shown(relative)} is not a relative path inside the folder")
    return tuple(p for p in pure.parts if p != ".")


def open_folder(folder, where: str, follow: bool = True) -> int:
    """A descriptor of the folder ``folder`` (``follow`` False: refused when it is itself a
    symbolic link). The caller closes it."""
    try:
        return os.open(folder, os.O_RDONLY | _DIRECTORY | (0 if follow else _NOFOLLOW))
    except NotADirectoryError:
        raise InputError(f"{where}: not a folder") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow:
            raise InputError(f"{where}: is a symbolic link; an input folder is read only "
                             "from inside it, never through a link") from None  # fmt: skip
        if isinstance(exc, FileNotFoundError):
            raise InputError(f"{where}: no such folder") from None
        raise InputError(f"{where}: cannot read it ({exc.strerror})") from None


def open_inside(folder, relative: str, where: str, kind: str | None = None,
                limit: int | None = None):  # fmt: skip
    """``folder / relative`` opened for binary reading, every component below ``folder``
    opened from its parent's descriptor with ``O_NOFOLLOW`` (a symbolic link anywhere below
    ``folder`` is refused, never followed), the file a regular one within its limit."""
    limit = LIMITS[kind] if limit is None and kind is not None else limit
    parts = _parts(relative, where)
    fd = open_folder(folder, where)
    try:
        for part in parts[:-1]:
            try:
                child = os.open(part, os.O_RDONLY | _DIRECTORY | _NOFOLLOW, dir_fd=fd)
            except OSError as exc:
                if exc.errno == errno.ENOTDIR:  # a link to a folder (O_NOFOLLOW|O_DIRECTORY)
                    raise _open_error(OSError(errno.ELOOP, "link"), where, False) from None
                raise _open_error(exc, where, False) from None
            os.close(fd)
            fd = child
        try:
            file_fd = os.open(parts[-1], os.O_RDONLY | _NONBLOCK | _NOFOLLOW, dir_fd=fd)
        except OSError as exc:
            raise _open_error(exc, where, False) from None
    finally:
        os.close(fd)
    return _checked_descriptor(file_fd, where, limit, kind)


def read_inside(folder, relative: str, where: str, kind: str | None = None,
                limit: int | None = None) -> bytes:  # fmt: skip
    """The bytes of ``folder / relative`` (:func:`open_inside`)."""
    limit = LIMITS[kind] if limit is None and kind is not None else limit
    with open_inside(folder, relative, where, kind, limit) as fh:
        return _read_all(fh, where, limit, kind)


# --------------------------------------------------------------------------------------
# TOML.

_BOM = b"\xef\xbb\xbf"
#: What the TOML shape scan stops at: quotes, comments, line ends, brackets, separators, dots.
_TOML_MARK = re.compile(r"""["'#\n=\[\]{},.]""")
_DIGIT_RUN = re.compile(rf"[0-9A-Fa-f_]{{{MAX_DIGITS + 1},}}")


def _string_end(text: str, start: int) -> int:
    """The index after the TOML string that opens at ``start`` (a basic ``"``, a literal
    ``'``, or their triple-quoted multi-line forms); the end of the text if unterminated."""
    quote = text[start]
    triple = text.startswith(quote * 3, start)
    close = quote * 3 if triple else quote
    i = start + len(close)
    while True:
        j = text.find(close, i)
        if j < 0:
            return len(text)
        if quote == '"':  # an odd run of backslashes before it escapes it
            k = j
            while k > start and text[k - 1] == "\\":
                k -= 1
            if (j - k) % 2:
                i = j + 1
                continue
        if not triple and "\n" in text[i:j]:
            return len(text)  # a one-line string may not span lines: tomllib reports it
        end = j + len(close)
        while triple and text.startswith(quote, end) and end - j < 5:
            end += 1  # up to two quotes may end a multi-line string's content
        return end


def toml_depth(text: str) -> int:
    """The deepest nesting of a TOML text, counted as its parsed value nests (each table and
    array one level, the document itself one): the current table's header parts (an array of
    tables one more), a dotted key's parts, open arrays and inline tables; outside strings and
    comments. Never less than the real nesting (a malformed text may count more); linear in
    the text's length."""
    levels: list[tuple[str, int]] = []  # open arrays and inline tables: (bracket, level)
    table, deepest, pos = 1, 1, 0  # the level of the current table (the document: 1)
    in_key, header, double, dots, value = True, False, False, 0, 1
    while deepest <= TOML_DEPTH:
        match = _TOML_MARK.search(text, pos)
        if match is None:
            break
        char, pos = match.group(), match.end()
        if char in "\"'":
            pos = _string_end(text, match.start())
        elif char == "#":
            end = text.find("\n", pos)
            pos = len(text) if end < 0 else end
        elif char == "\n":
            if header:
                table, header = dots + 2 + double, False
                deepest = max(deepest, table)
            if not levels:
                in_key, dots = True, 0
        elif char == "[" and in_key and not levels:  # a table header: [a.b] or [[a.b]]
            header, dots = True, 0
            double = text.startswith("[", pos)
            pos += double
        elif char == "=" and in_key:
            value = (levels[-1][1] if levels else table) + dots
            deepest = max(deepest, value)
            in_key = False
        elif char == "." and in_key:
            dots += 1
        elif char in "[{" and not in_key:
            value += 1
            levels.append((char, value))
            deepest = max(deepest, value)
            in_key, dots = char == "{", 0
        elif char in "]}" and levels:
            levels.pop()
            in_key = False
            value = levels[-1][1] if levels else value
        elif char == "," and levels:
            in_key, dots = levels[-1][0] == "{", 0
            value = levels[-1][1]
    if header:
        deepest = max(deepest, dots + 2 + double)
    return deepest


def _outside_strings(text: str) -> str:
    """The text with its TOML strings and comments blanked (for the digit scan)."""
    out, pos = [], 0
    for match in re.finditer(r"""["'#]""", text):
        if match.start() < pos:
            continue
        out.append(text[pos : match.start()])
        if match.group() == "#":
            end = text.find("\n", match.start())
            pos = len(text) if end < 0 else end
        else:
            pos = _string_end(text, match.start())
        out.append(" ")
    out.append(text[pos:])
    return "".join(out)


def decode_text(raw: bytes, where: str) -> str:
    """UTF-8 text (a leading byte-order mark dropped, as Notepad and spreadsheets write
    it); UTF-16 and binary data are refused by name."""
    if raw.startswith(_BOM):
        raw = raw[len(_BOM) :]
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")) or b"\0" in raw:
        raise InputError(f"{where}: not a UTF-8 text file (UTF-16 or binary); save it as UTF-8")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{where}: not a UTF-8 text file (byte {exc.start}: "
                         f"{exc.reason})") from None  # fmt: skip


def loads_toml(text: str, where: str) -> dict:
    """A TOML text parsed, its nesting and its numbers' digits bounded first (module
    docstring); InputError naming what is wrong."""
    import tomllib

    depth = toml_depth(text)
    if depth > TOML_DEPTH:
        raise InputError(f"{where}: tables, arrays or dotted keys nested deeper than "
                         f"{TOML_DEPTH}; a settings file is a few flat tables")  # fmt: skip
    long_number = _DIGIT_RUN.search(_outside_strings(text))
    if long_number is not None:
        line = text.count("\n", 0, long_number.start()) + 1
        raise InputError(f"{where}, line {line}: a number of more than {MAX_DIGITS} digits; "
                         "no setting needs more than 17")  # fmt: skip
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: not valid TOML ({exc})") from None
    except (RecursionError, ValueError) as exc:  # depth, or a number Python will not convert
        raise InputError(f"{where}: not valid TOML ({' '.join(str(exc).split())[:120]})") from None


def read_toml(path, where: str, kind: str) -> dict:
    """A TOML input file (``-``: standard input) of ``kind``, read within its limit,
    decoded and parsed (:func:`decode_text`, :func:`loads_toml`)."""
    return loads_toml(decode_text(read_input(path, where, kind), where), where)


__all__ = [
    "LIMITS", "LINE_LIMIT", "MAX_DIGITS", "STDIO", "TOML_DEPTH", "decode_text", "describe",
    "is_stdio", "loads_toml", "open_folder", "open_inside", "open_regular", "read_input",
    "read_inside", "read_regular", "read_toml", "toml_depth",
]  # fmt: skip
