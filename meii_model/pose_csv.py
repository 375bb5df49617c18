"""Wrist poses to and from CSV files (``meii-model solve --input/--output``).

Input header (any order, an optional ``time`` column passed through):
``alpha_deg,beta_deg,xc_m`` or ``alpha_rad,beta_rad,xc_m`` (inverse kinematics) or
``l1_m,l2_m,l3_m`` (forward kinematics). Output: the 12 variables of Eq. 4, q9..q17 of the
serial chain, and per pose the Newton iterations, the residual max|phi| (m) and the status.
Degrees appear only in input column names that say so; the output is SI.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model.errors import InputError
from meii_model.kinematics.rps import FORWARD, INVERSE, VARIABLES, RPSSolution, Status, solve_rps
from meii_model.kinematics.serial_map import serial_from_rps

#: Accepted input layouts: column names -> (given variables, factor to SI per column).
LAYOUTS = {
    ("alpha_deg", "beta_deg", "xc_m"): (INVERSE, (math.pi / 180, math.pi / 180, 1.0)),
    ("alpha_rad", "beta_rad", "xc_m"): (INVERSE, (1.0, 1.0, 1.0)),
    ("l1_m", "l2_m", "l3_m"): (FORWARD, (1.0, 1.0, 1.0)),
}

RPS_COLUMNS = tuple(
    f"{name}_{'m' if name[0] in 'lxyz' else 'rad'}" for name in VARIABLES
)  # theta1_rad, ..., l1_m, ..., alpha_rad, ..., xc_m, yc_m, zc_m
SERIAL_COLUMNS = tuple(f"q{k}_{'m' if 12 <= k <= 14 else 'rad'}" for k in range(9, 18))
STATUS_NAMES = {s: s.name.lower() for s in Status}


@dataclass(frozen=True)
class PoseTable:
    """The parsed input: the given variables (SI), their names, and the time column."""

    given: tuple[str, str, str]
    values: np.ndarray  # (N, 3), SI
    time: np.ndarray | None


def read_poses(path: Path) -> PoseTable:
    """The poses of a CSV file; bad input names the line, the column and the value."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise InputError(f"--input {path}: no such file") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"--input {path}: not UTF-8 text ({exc.reason})") from None
    header = [h.strip() for h in rows[0]] if rows else []
    columns = [h for h in header if h != "time"]
    layout = next((key for key in LAYOUTS if sorted(key) == sorted(columns)), None)
    if layout is None:
        allowed = "; ".join(",".join(key) for key in LAYOUTS)
        raise InputError(
            f"--input {path}: header {','.join(header) or '(empty)'} is not one of: {allowed} "
            "(each optionally with a time column)"
        )
    data = [_parse_row(path, line, row, header)
            for line, row in enumerate(rows[1:], start=2) if row]  # fmt: skip
    if not data:
        raise InputError(f"--input {path}: no data rows after the header (line 1)")
    table = np.array(data, dtype=float)
    given, factors = LAYOUTS[layout]
    values = np.stack([table[:, header.index(c)] * f for c, f in zip(layout, factors, strict=True)],
                      axis=1)  # fmt: skip
    time = table[:, header.index("time")] if "time" in header else None
    return PoseTable(given, values, time)


def _parse_row(path: Path, line: int, row: list[str], header: list[str]) -> list[float]:
    if len(row) != len(header):
        raise InputError(
            f"--input {path}, line {line}: {len(row)} values, the header has {len(header)}"
        )
    out = []
    for name, text in zip(header, row, strict=True):
        try:
            out.append(float(text))
        except ValueError:
            raise InputError(
                f"--input {path}, line {line}, column {name}: {text.strip()!r} is not a number"
            ) from None
    return out


def solution_rows(sol: RPSSolution) -> tuple[list[str], list[list[str]]]:
    """Header and rows (strings) of the output CSV, exact to the last bit (repr)."""
    serial = serial_from_rps(sol.q)
    header = [*RPS_COLUMNS, *SERIAL_COLUMNS, "iterations", "residual", "status"]
    rows = []
    for i in range(len(sol)):
        numbers = [*sol.q[i], *serial[i]]
        rows.append([*(repr(float(v)) for v in numbers), str(int(sol.iterations[i])),
                     repr(float(sol.residual[i])), STATUS_NAMES[Status(int(sol.status[i]))]])
    return header, rows


def solve_file(src: Path, dst: Path) -> RPSSolution:
    """Solve every pose of ``src`` and write ``dst``; rows keep their order and time."""
    table = read_poses(src)
    sol = solve_rps(table.values, given=table.given)
    header, rows = solution_rows(sol)
    if table.time is not None:
        header = ["time", *header]
        rows = [[repr(float(t)), *row] for t, row in zip(table.time, rows, strict=True)]
    tmp = Path(dst).with_name(f".{Path(dst).name}.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)
    tmp.replace(dst)  # nothing half-written under the output name
    return sol
