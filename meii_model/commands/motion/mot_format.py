"""Writing the OpenSim motion file (.mot), and numbers fast: fixed point by table look-up
of four-digit groups (1e-12 resolution), not one ``%`` per number (``docs/motion.md``)."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.files.output import atomic_write
from meii_model.files.pipeline import ahead

Progress = Callable[[str, int, int], None]  # (stage, frames done, frames in all)


def _words(strings) -> np.ndarray:
    """ASCII strings of at most 4 characters as uint32 words, NUL-padded (NUL = no byte)."""
    return np.array([s.encode("ascii") for s in strings], dtype="S4").view(np.uint32)


GROUP = 10000  # four decimal digits per word


@functools.cache
def _digits() -> np.ndarray:
    """A four-digit group g as a word: index g "0042"; g + GROUP with trailing zeros dropped
    ("4200" -> "42", 0 -> nothing): the last written group of the decimals. Built on first
    use (20,000 strings), not at import."""
    return np.concatenate([_words(f"{i:04d}" for i in range(GROUP)),
                           _words(f"{i:04d}".rstrip("0") for i in range(GROUP))])  # fmt: skip


@functools.cache
def _leading() -> np.ndarray:
    """The most significant group with leading zeros dropped: index g "42"; g + GROUP:
    nothing (a zero group before the first digit)."""
    return np.concatenate([_words(f"{i:d}".rjust(4, "\0") for i in range(GROUP)),
                           np.zeros(GROUP, np.uint32)])  # fmt: skip


@functools.cache
def _word(text: str) -> np.uint32:
    return _words([text])[0]


DECIMALS = 12  # 1e-12 s, rad, m resolution; three four-digit groups
_EXACT = 2.0**53  # integers below this are exact in a double: the digit arithmetic is exact
BLOCK = 8192  # rows formatted at a time: the table (~2 MB) stays in cache (measured fastest)


@functools.cache
def _heads(delimiter: str) -> np.ndarray:
    """delimiter + sign + units digit + point: 40 words, index neg*20 + point*10 + digit."""
    return _words(
        f"{delimiter}{'-' if neg else ''}{digit}{'.' if point else ''}"
        for neg in (0, 1) for point in (0, 1) for digit in range(10)
    )  # fmt: skip


@dataclass(frozen=True)
class _Column:
    """How one column is written: ``constant`` bytes, or fixed point with ``decimals``
    and ``int_words`` four-digit groups before the point (0: the compact head word, for
    |x| < 9.5: delimiter, sign, units digit and point in one word)."""

    delimiter: str
    constant: bytes | None = None
    decimals: int = DECIMALS
    int_words: int = 0

    @property
    def width(self) -> int:
        """Words per row."""
        if self.constant is not None:
            return len(self.constant) // 4
        if self.int_words == 0:
            return 1 + self.decimals // 4
        return 1 + self.int_words + (1 + self.decimals // 4 if self.decimals else 0)


def _exact_positional(value: float) -> str:
    """The shortest digits that round-trip ``value``, without an exponent ("0.00001");
    round-off below ``ZERO_SNAP`` as 0, like ``writers.fmt``."""
    from meii_model.writers._format import ZERO_SNAP  # here: the writers import lxml

    if abs(value) < ZERO_SNAP:
        return "0"
    return np.format_float_positional(value, unique=True, trim="-")


def _plan(column: np.ndarray, delimiter: str) -> _Column:
    if column.size == 0:
        return _Column(delimiter, constant=b"")
    lowest, highest = float(column.min()), float(column.max())  # NaN propagates
    if not (math.isfinite(lowest) and math.isfinite(highest)):
        raise ValueError("format_rows: NaN or infinite value")
    if lowest == highest:  # e.g. a passive coordinate: exact, written once
        text = (delimiter + _exact_positional(lowest)).encode("ascii")
        return _Column(delimiter, constant=text.ljust(-(-len(text) // 4) * 4, b"\0"))
    top = max(-lowest, highest)
    if top < 9.5:  # rint(x 1e12) keeps the units digit below 10
        return _Column(delimiter)
    for decimals in (12, 8, 4, 0):
        if (top + 1.0) * 10.0**decimals < _EXACT:
            digits = len(str(int(top + 1.0)))
            return _Column(delimiter, decimals=decimals, int_words=-(-digits // 4))
    raise ValueError(f"format_rows: |value| {top:g} too large for the fixed-point format")


def _split(values: np.ndarray, power: float) -> tuple[np.ndarray, np.ndarray]:
    """(values // power, values % power) for non-negative integers held as doubles, exact
    and much faster than int64 division. Exact because (values // power + 1) * power stays
    below 2**53 (``_plan`` chooses the decimals so): a remainder r >= 1 keeps the quotient
    at least 1/power above an integer, more than the division's rounding error; r = 0
    divides exactly."""
    high = np.floor(values / power)
    return high, values - high * power


def _column_into(out: np.ndarray, column: np.ndarray, plan: _Column) -> None:
    """Write one column's words into ``out`` (rows, plan.width), a view of the table."""
    if plan.constant is not None:
        out[:] = np.frombuffer(plan.constant, np.uint32)
        return
    table, leading = _digits(), _leading()
    scaled = np.rint(column * 10.0**plan.decimals)
    neg = scaled < 0  # -0.0 and values that round to 0 are written "0"
    integer, rest = _split(np.abs(scaled), 10.0**plan.decimals)
    groups = plan.decimals // 4
    zero_after = np.ones(column.shape[0], dtype=bool)  # all later groups zero: strip zeros
    for k in range(groups - 1, -1, -1):  # least significant group first
        rest, group = _split(rest, float(GROUP)) if k else (rest, rest)
        index = group.astype(np.intp)
        out[:, plan.width - groups + k] = table.take(index + GROUP * zero_after)
        zero_after &= index == 0
    if plan.int_words == 0:
        head = neg * 20 + (~zero_after) * 10 + integer.astype(np.intp)
        out[:, 0] = _heads(plan.delimiter).take(head)
        return
    out[:, 0] = np.where(neg, *_words([plan.delimiter + "-", plan.delimiter]))
    zero_before = np.ones(column.shape[0], dtype=bool)  # all earlier groups zero
    for k in range(plan.int_words):
        digits, integer = _split(integer, float(GROUP) ** (plan.int_words - 1 - k))
        index = digits.astype(np.intp)
        if k < plan.int_words - 1:
            word = np.where(zero_before, leading.take(index + GROUP * (index == 0)),
                            table.take(index))  # fmt: skip
        else:  # the units group: at least one digit
            word = np.where(zero_before, leading.take(index), table.take(index))
        out[:, 1 + k] = word
        zero_before &= index == 0
    if plan.decimals:
        out[:, 1 + plan.int_words] = np.where(zero_after, 0, _word("."))


def format_rows(
    columns: Sequence[np.ndarray], delimiter: str = "\t", block: int = BLOCK,
    ranges: Sequence[tuple[float, float]] | None = None,
) -> Iterator[bytes]:
    """Text of a table, one line per row, in blocks of ``block`` rows.

    Numbers are fixed point with 12 decimals (trailing zeros dropped: 0.001, 2, -0.5) for
    |x| < 9000, so within 5e-13 of the value; larger magnitudes keep 8, 4 or 0 decimals (an
    integer below 2**53 is exact). A constant column is written exactly (the shortest digits
    that round-trip, still without exponent; round-off below 1e-15 as 0).
    Raises ValueError for NaN or infinite values.

    How: every column becomes uint32 words of four characters, looked up by four-digit group;
    NUL bytes stand for characters not written, and one ``bytes.translate`` removes them.
    """
    columns = [np.asarray(c, dtype=float) for c in columns]
    # ``ranges``: each column's (lowest, highest) over a whole table written in parts, so
    # that every part is written as the whole would be (the plan depends on those only)
    spans = columns if ranges is None else [np.array(r, dtype=float) for r in ranges]
    plans = [_plan(c, "" if k == 0 else delimiter) for k, c in enumerate(spans)]
    n = columns[0].shape[0] if columns else 0
    width = sum(p.width for p in plans) + 1
    for start in range(0, n, block):
        stop = min(n, start + block)
        table = np.empty((stop - start, width), np.uint32)
        offset = 0
        for column, plan in zip(columns, plans, strict=True):
            _column_into(table[:, offset : offset + plan.width], column[start:stop], plan)
            offset += plan.width
        table[:, offset] = _word("\n")
        yield table.tobytes().translate(None, b"\0")


# --------------------------------------------------------------------------------------
# The motion file.


def mot_header(name: str, rows: int, columns: int, metadata: dict[str, str]) -> str:
    """The header of an OpenSim motion file: readable by ``Storage`` (name, version, nRows,
    nColumns, ``endheader``) and by ``TimeSeriesTable`` (key=value pairs)."""
    lines = [name, "version=1", f"nRows={rows}", f"nColumns={columns}", "inDegrees=no"]
    for key, value in metadata.items():
        if "\n" in value or "=" in key:
            raise ValueError(f"mot_header: metadata {key!r} = {value!r} must be one line")
        lines.append(f"{key}={value}")
    lines.append("endheader")
    return "\n".join(lines) + "\n"


def write_mot(
    path: str | Path, time: np.ndarray, q: np.ndarray, names: Sequence[str],
    metadata: dict[str, str] | None = None, progress: Progress | None = None,
    option: str = "-o", inputs=(), folders=(),
) -> Path:  # fmt: skip
    """Write ``time`` (N,) and the coordinates ``q`` (N, len(names)) as a .mot file, in SI
    units (``inDegrees=no``), tab separated, by :func:`meii_model.files.output.atomic_write`: no
    half-written file under ``path``, and an unwritable place is an InputError naming
    ``option`` and the path."""
    path = Path(path)
    q = np.asarray(q, dtype=float)
    n = q.shape[0]
    header = mot_header(path.stem, n, len(names) + 1, metadata or {})
    header += "\t".join(["time", *names]) + "\n"

    def chunks() -> Iterator[bytes]:
        yield header.encode("utf-8")
        columns = [time, *(q[:, k] for k in range(q.shape[1]))]
        for block, text in enumerate(format_rows(columns)):
            yield text
            if progress is not None:
                progress("writing", min(n, (block + 1) * BLOCK), n)

    return atomic_write(path, chunks(), option, inputs=inputs, folders=folders)


def write_mot_blocks(
    path: str | Path, blocks: Callable[[], Iterator[np.ndarray]], rows: int,
    ranges: Sequence[tuple[float, float]], names: Sequence[str],
    metadata: dict[str, str] | None = None, progress: Progress | None = None,
    option: str = "-o", inputs=(), folders=(),
) -> Path:  # fmt: skip
    """:func:`write_mot` for a table too long to hold: ``blocks()`` yields consecutive
    (rows, 1 + len(names)) arrays of time and coordinates, ``rows`` in all, whose columns
    span ``ranges``; the bytes are those :func:`write_mot` writes for the whole table."""
    path = Path(path)
    header = mot_header(path.stem, rows, len(names) + 1, metadata or {})
    header += "\t".join(["time", *names]) + "\n"

    def chunks() -> Iterator[bytes]:
        yield header.encode("utf-8")
        done = 0
        for table in blocks():
            columns = [table[:, k] for k in range(table.shape[1])]
            yield from format_rows(columns, ranges=ranges)
            done += table.shape[0]
            if progress is not None:
                progress("writing", done, rows)

    return atomic_write(path, ahead(chunks()), option, inputs=inputs,
                        folders=folders)  # formatted while written
