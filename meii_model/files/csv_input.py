"""What the CSV tools share (``meii-model solve --input``, ``meii-model motion``).

- reading: :func:`read_bytes`, :func:`read_blocks` (streamed, every line at most
  :data:`~meii_model.files.reading.LINE_LIMIT` bytes), :func:`decode` (UTF-8, a byte-order
  mark and Windows or old Mac line ends accepted, in a stream too), :func:`split_header`
  (comment lines ``#`` and blank lines before the header skipped, names stripped of blanks
  and quotes);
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

from meii_model.errors import InputError, cut, shown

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
    """The bytes of a CSV file (``-``: standard input), every line end made a line feed and
    every line within :data:`~meii_model.files.reading.LINE_LIMIT` bytes: :func:`read_blocks`
    joined. A pipe is read; a folder or a device (``/dev/zero`` never ends) is refused
    (:func:`_open_input`)."""
    blocks = read_blocks(path, where, "", BLOCK_BYTES, header=False)
    return b"".join(block for _line, block in blocks)


def parse_float(text: str) -> float:
    """A CSV number: what ``float`` reads, except digit separators (``1_0`` is not 10) and
    digits other than ASCII 0-9 (``float`` reads full-width and Arabic-Indic digits).
    ValueError otherwise."""
    if "_" in text or not text.isascii():
        raise ValueError(text)
    return float(text)


def check_duplicates(names: list[str], where: str) -> None:
    """Refuse a header that names a column twice (``time,time``)."""
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise InputError(f"{where}: column {shown(', '.join(duplicates))} given twice in the "
                         f"header {cut(','.join(names))}; keep one")  # fmt: skip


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
    if len(raw) > HEADER_LIMIT:
        raise InputError(f"{where}: no header in the first {HEADER_LIMIT >> 20} MB (comment and "
                         f"blank lines included); allowed: {allowed}")  # fmt: skip
    raise InputError(f"{where}: empty file: no header; allowed: {allowed}")


#: Bytes read at a time by :func:`read_blocks`: a block of about 100,000 rows, parsed,
#: solved and written before the next is read, so that memory stays bounded.
BLOCK_BYTES = 4 << 20
#: The header must come within this many bytes (comment lines included).
HEADER_LIMIT = 1 << 20


def _normalized(read, block_bytes: int):
    """The stream's bytes, chunk by chunk, with CR LF and a lone CR made LF (a CR at a
    chunk's end waits for the next chunk's first byte)."""
    carry = b""
    while True:
        chunk = read(block_bytes)
        if not chunk:
            if carry:
                yield b"\n"
            return
        chunk = carry + chunk
        carry = b""
        if chunk.endswith(b"\r"):
            chunk, carry = chunk[:-1], b"\r"
        if b"\r" in chunk:
            chunk = chunk.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
        yield chunk


def _check_lines(block: bytes, where: str, line: int) -> None:
    """Refuse a block holding a line longer than :data:`~meii_model.files.reading.LINE_LIMIT`
    (``line``: the block's first line number)."""
    import numpy as np

    from meii_model.files.reading import LINE_LIMIT

    if len(block) <= LINE_LIMIT:
        return
    ends = np.flatnonzero(np.frombuffer(block, np.uint8) == 10)
    lengths = np.concatenate([ends, [len(block)]]) - np.concatenate([[0], ends + 1])
    longest = int(np.argmax(lengths))
    if lengths[longest] > LINE_LIMIT:
        raise InputError(f"{where}, line {line + longest}: longer than {LINE_LIMIT} bytes; a "
                         "row of this file is a few hundred")  # fmt: skip


def read_blocks(path, where: str, allowed: str, block_bytes: int = BLOCK_BYTES,
                header: bool = True):  # fmt: skip
    """The :class:`Header` of a CSV file (``-``: standard input), then (first line number,
    bytes of whole lines) of the data after it, block by block of about ``block_bytes``:
    what the streaming readers parse one block at a time, in bounded memory. Every line end
    is made a line feed (Windows CR LF, old Mac CR); a line longer than
    :data:`~meii_model.files.reading.LINE_LIMIT` is refused before it is held whole.
    ``header`` False: no header is looked for (the blocks start at line 1)."""
    import sys

    from meii_model.files.output import STDIO

    stream = sys.stdin.buffer if str(path) == STDIO else _open_input(path, where)
    with stream if stream is not sys.stdin.buffer else _nullcontext(stream):
        chunks = _normalized(stream.read, block_bytes)
        head, more, found = b"", b"-", Header(0, [], 0)
        while header and more:  # whole lines, up to the header's (within HEADER_LIMIT bytes)
            more = next(chunks, b"")
            head += more
            cut = head.rfind(b"\n") + 1 if more else len(head)
            try:
                found = split_header(head[:cut], where, allowed)
                break
            except InputError:
                if not more or len(head) > HEADER_LIMIT:
                    raise
        if header:
            yield found
        pending, line = head[found.offset :], found.line + 1
        while True:
            more = next(chunks, b"")
            if more:
                pending += more
                cut = pending.rfind(b"\n") + 1
                if cut == 0:
                    _check_lines(pending, where, line)
                    continue
                block, pending = pending[:cut], pending[cut:]
            else:
                block, pending = pending, b""
            if block:
                _check_lines(block, where, line)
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
    """The reason for a value that does not parse: ``l3_m = '' is not a number`` (cut to a
    readable length and escaped; digits other than ASCII 0-9 named as such)."""
    text = text.strip()
    return f"{column} = {shown(text)} is not a number{non_ascii_digits(text)}"


def non_ascii_digits(text: str) -> str:
    """``" (digits must be ASCII 0-9)"`` when ``text`` holds digits of another script
    (full-width, Arabic-Indic: Python's ``float`` would read them), else ``""``."""
    if text.isascii() or not any(c.isdigit() for c in text):
        return ""
    return " (digits must be ASCII 0-9)"


def wrong_width(values: int, columns: int) -> str:
    """The reason for a row of the wrong length: ``5 values; the header has 6 columns``."""
    return f"{values} values; the header has {columns} columns"


def check_output(path: str | Path, option: str, inputs=(), folders=()) -> Path:
    """Refuse a file to write before any work is done (:func:`meii_model.files.output.check_output`:
    a folder, a folder that does not exist, a symbolic link, a device, one of ``inputs``, a
    place inside one of the input ``folders``)."""
    from meii_model.files.output import check_output as check

    return check(path, option, inputs, folders=folders)
