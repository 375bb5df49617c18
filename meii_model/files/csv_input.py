"""What the CSV tools share (``meii-model solve --input``, ``meii-model motion``).

- reading: :func:`read_bytes`, :func:`decode` (UTF-8, a byte-order mark and Windows or old Mac
  line ends accepted), :func:`split_header` (comment lines ``#`` and blank lines before the
  header skipped, names stripped of blanks and quotes);
- units: every column name ends in its unit, ``_rad``, ``_deg`` or ``_m``
  (:data:`SUFFIXES`, :func:`si_factor`); the SI unit of each quantity comes from where the
  quantity is defined (``Coordinate.unit``, ``rps.VARIABLE_UNITS``);
- one-line errors: :func:`at_line` (line and column), the reasons :func:`not_a_number` and
  :func:`wrong_width` of a row, and :func:`check_output` for a file about to be written
  (before any work is done).

Every error is an :class:`~meii_model.errors.InputError` that starts with ``where`` (the
option and the path, e.g. ``--input poses.csv``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from meii_model.errors import InputError

BOM = b"\xef\xbb\xbf"  # the UTF-8 byte-order mark, as spreadsheets write it

#: SI unit -> the unit suffixes a column of that quantity may carry.
SUFFIXES: dict[str, tuple[str, ...]] = {"rad": ("rad", "deg"), "m": ("m",)}
#: Unit suffix -> factor to SI.
FACTORS: dict[str, float] = {"rad": 1.0, "deg": math.pi / 180.0, "m": 1.0}


def column_names(quantity: str, si_unit: str) -> tuple[str, ...]:
    """The column names that may give ``quantity`` (SI unit ``si_unit``): elbow_rad, elbow_deg."""
    return tuple(f"{quantity}_{suffix}" for suffix in SUFFIXES[si_unit])


def suffix(column: str) -> str:
    """The unit suffix of a column name: ``alpha_deg`` -> ``deg``."""
    return column.rpartition("_")[2]


def si_factor(column: str) -> float:
    """The factor that turns a column's values into SI units (KeyError: no unit suffix)."""
    return FACTORS[suffix(column)]


def in_column_unit(column: str, si_value: float) -> str:
    """An SI value in the unit of its column, for messages: ``10 deg``, ``0.12 m``."""
    unit = suffix(column)
    return f"{si_value / FACTORS.get(unit, 1.0):.12g} {unit}"


def read_bytes(path: str | Path, where: str) -> bytes:
    """The bytes of a CSV file (``-``: standard input). A pipe is read; a folder or a
    device (``/dev/zero`` never ends) is refused (:func:`_open_input`)."""
    import sys

    if str(path) == "-":
        return sys.stdin.buffer.read()
    with _open_input(path, where) as fh:
        try:
            return fh.read()
        except OSError as exc:
            raise InputError(f"{where}: cannot read it ({exc.strerror})") from None


def parse_float(text: str) -> float:
    """A CSV number: what ``float`` reads, except digit separators (``1_0`` is not 10).
    ValueError otherwise."""
    if "_" in text:
        raise ValueError(text)
    return float(text)


def check_duplicates(names: list[str], where: str) -> None:
    """Refuse a header that names a column twice (``time,time``)."""
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise InputError(f"{where}: column {', '.join(duplicates)} given twice in the header "
                         f"{','.join(names)}; keep one")  # fmt: skip


def decode(data: bytes, where: str) -> str:
    """UTF-8 text with ``\\n`` line ends (a byte-order mark at the start is dropped)."""
    if data.startswith(BOM):
        data = data[len(BOM) :]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{where}: not a UTF-8 text file ({exc})") from None
    if "\0" in text:
        raise InputError(f"{where}: not a UTF-8 text file (NUL bytes: a binary file)")
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


@dataclass(frozen=True)
class Header:
    """The header of a CSV file: its 1-based ``line``, its column ``names`` and the byte
    ``offset`` of the data after it."""

    line: int
    names: list[str]
    offset: int


def split_header(raw: bytes, where: str, allowed: str) -> Header:
    """The first line that is neither blank nor a ``#`` comment, split at commas. Only the
    lines up to the header are decoded: the data can go to a fast reader as it is.
    ``allowed`` (the headers the tool takes) goes into the error for a file without one."""
    pos = len(BOM) if raw.startswith(BOM) else 0
    line_no = 0
    while pos < len(raw):
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        line_no += 1
        line = decode(raw[pos:end], where).strip()
        pos = end + 1
        if line and not line.startswith("#"):
            names = [name.strip().strip('"').strip() for name in line.split(",")]
            return Header(line_no, names, pos)
    raise InputError(f"{where}: empty file: no header; allowed: {allowed}")


#: Bytes read at a time by :func:`read_blocks`: a block of about 100,000 rows, parsed,
#: solved and written before the next is read, so that memory stays bounded.
BLOCK_BYTES = 4 << 20
#: The header must come within this many bytes (comment lines included).
HEADER_LIMIT = 1 << 20


def read_blocks(path, where: str, allowed: str, block_bytes: int = BLOCK_BYTES):
    """The :class:`Header` of a CSV file (``-``: standard input), then (first line number,
    bytes of whole lines) of the data after it, block by block of about ``block_bytes``:
    what the streaming readers parse one block at a time, in bounded memory."""
    import sys

    from meii_model.files.output import STDIO

    stream = sys.stdin.buffer if str(path) == STDIO else _open_input(path, where)
    with stream if stream is not sys.stdin.buffer else _nullcontext(stream):
        head, more = b"", b"-"
        while more:  # whole lines, up to the header's (within HEADER_LIMIT bytes)
            more = stream.read(block_bytes)
            head += more
            cut = head.rfind(b"\n") + 1 if more else len(head)
            try:
                header = split_header(head[:cut], where, allowed)
                break
            except InputError:
                if not more or len(head) > HEADER_LIMIT:
                    raise
        yield header
        pending, line = head[header.offset :], header.line + 1
        while True:
            more = stream.read(block_bytes)
            if more:
                pending += more
                cut = pending.rfind(b"\n") + 1
                if cut == 0:
                    continue
                block, pending = pending[:cut], pending[cut:]
            else:
                block, pending = pending, b""
            if block:
                yield line, block
                line += block.count(b"\n")
            if not more:
                return


class _nullcontext:
    def __init__(self, value):
        self.value = value

    def __enter__(self):
        return self.value

    def __exit__(self, *exc):
        return False


def _open_input(path, where: str):
    """The CSV opened for reading (the refusals of :func:`read_bytes`)."""
    import os
    import stat

    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    except OSError as exc:
        raise InputError(f"{where}: cannot read it ({exc.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{where}: is a folder, not a CSV file")
    if not (stat.S_ISREG(info.st_mode) or stat.S_ISFIFO(info.st_mode)):
        raise InputError(f"{where}: is a device, not a CSV file")
    try:
        return open(path, "rb")  # noqa: SIM115 - closed by the caller's with
    except OSError as exc:
        raise InputError(f"{where}: cannot read it ({exc.strerror})") from None


def at_line(where: str, line: int, column: str | None = None) -> str:
    """Where in a file a value is: ``--input p.csv, line 3, column beta_deg``."""
    return f"{where}, line {line}" + (f", column {column}" if column is not None else "")


def not_a_number(column: str, text: str) -> str:
    """The reason for a value that does not parse: ``l3_m = '' is not a number``."""
    return f"{column} = {text.strip()!r} is not a number"


def wrong_width(values: int, columns: int) -> str:
    """The reason for a row of the wrong length: ``5 values; the header has 6 columns``."""
    return f"{values} values; the header has {columns} columns"


def check_output(path: str | Path, option: str, inputs=(), folders=()) -> Path:
    """Refuse a file to write before any work is done (:func:`meii_model.files.output.check_output`:
    a folder, a folder that does not exist, a symbolic link, a device, one of ``inputs``, a
    place inside one of the input ``folders``)."""
    from meii_model.files.output import check_output as check

    return check(path, option, inputs, folders=folders)
