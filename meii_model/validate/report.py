"""What a validation finds: failures, checks, the report, its table and ``validation.json``.

A :class:`CheckResult` is one row of the table: a worst error against its tolerance (or a
count of mismatches against 0). A :class:`Failure` names the file, the element (frame, body,
joint, coordinate or constraint) and, where it depends on one, the configuration (its
index among the samples and its q values).

``validation.json`` is deterministic: keys sorted, no timestamps, no timings, no absolute
paths; it holds the samples and seed, every configuration's q and every figure. It follows
``meii_model/files/schemas/validation.schema.json`` (``format_version``): every check has a stable
``id`` (:func:`check_id`) beside its display ``name``, the report carries the SHA-256 of the
``manifest.json`` it checked, and a Table 7 frame is keyed as in the manifest ("4p" for 4',
:func:`meii_model.writers.manifest.frame_key`).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from meii_model import __version__
from meii_model.kinematics.serial import FRAMES
from meii_model.writers.manifest import frame_key

VALIDATION_NAME = "validation.json"
#: The version of the layout of validation.json (its JSON Schema's): the major number changes
#: when a key is removed or changes meaning, the minor when one is added.
FORMAT_VERSION = "1.0"
#: Table 7 labels that are not already their own key ("4'" -> "4p").
_FRAME_KEYS = {f.id: frame_key(f.id) for f in FRAMES if frame_key(f.id) != f.id}
#: How many failures the terminal lists (all of them are in validation.json).
SHOWN_FAILURES = 25
#: The element of the failure of an engine that is not installed: "engine opensim".
ENGINE_ELEMENT = "engine "


def check_id(name: str) -> str:
    """The stable identifier of the check called ``name``: its words in lower case joined by
    "-", a comparison's "~" as "vs" ("poses position: reference ~ urdf/yourdfpy" ->
    "poses-position-reference-vs-urdf-yourdfpy")."""
    words = re.sub(r"[^a-z0-9]+", "-", name.lower().replace("~", " vs ").replace("'", "p"))
    return words.strip("-")


def describe_q(q) -> str:
    """q1..q18 of one configuration, compact but exact enough to reproduce it (10 digits)."""
    return "[" + ", ".join(f"{float(v):.10g}" for v in np.ravel(q)) + "]"


@dataclass(frozen=True)
class Failure:
    """One disagreement: ``message`` is the whole one-line story."""

    file: str  # the file(s) at fault, e.g. "meii_exo.urdf"
    element: str  # e.g. "frame 4 (forearm)", "body rail1", "coordinate elbow_flexion"
    message: str
    configuration: int | None = None  # index into the report's configurations
    q: tuple[float, ...] | None = None

    def text(self) -> str:
        if self.configuration is None:
            return self.message
        return f"{self.message} at configuration {self.configuration} q = {describe_q(self.q)}"

    def as_dict(self) -> dict:
        return {
            "file": self.file,
            "element": self.element,
            "message": self.text(),
            "configuration": self.configuration,
        }


@dataclass(frozen=True)
class CheckResult:
    """One row of the table.

    ``worst`` is the largest error found (in ``unit``) or, for a count check, the number of
    mismatches; ``tolerance`` what it may reach. ``details`` holds every figure for the JSON.
    """

    name: str
    group: str  # hashes, load, poses, closures, assembly, inertia, dynamics, coordinates, ...
    worst: float
    tolerance: float
    unit: str
    failures: tuple[Failure, ...] = ()
    details: dict = field(default_factory=dict)
    counted: bool = False  # worst is a count of mismatches, not an error
    #: The stable identifier, for a check whose display name holds figures; default
    #: :func:`check_id` of the name.
    key: str = ""

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def id(self) -> str:
        return self.key or check_id(self.name)

    def as_dict(self) -> dict:
        return {
            "id": self.id,
            "name": self.name,
            "group": self.group,
            "worst": json_number(self.worst),
            "tolerance": json_number(self.tolerance),
            "unit": self.unit,
            "passed": self.passed,
            "failures": [f.as_dict() for f in self.failures],
            "details": json_ready(self.details),
        }


def count_check(name: str, group: str, unit: str, failures, details=None) -> CheckResult:
    """A check whose figure is the number of mismatches (tolerance 0)."""
    failures = tuple(failures)
    return CheckResult(
        name, group, float(len(failures)), 0.0, unit, failures, details or {}, counted=True
    )


@dataclass(frozen=True, eq=False)
class ValidationReport:
    """The outcome of :func:`meii_model.validate.validate_build`."""

    build_dir: Path
    arm: str
    robot_name: str
    samples: int
    seed: int
    configurations: np.ndarray  # (N, 18)
    checks: tuple[CheckResult, ...]
    timings: dict[str, float] = field(default_factory=dict)  # seconds; not in the JSON
    json_path: Path | None = None
    #: Optional engines that are not installed -> the ``pip install`` that installs them;
    #: each is also a failed row (``engine <name>: not installed``).
    missing_engines: dict[str, str] = field(default_factory=dict)
    #: SHA-256 of the manifest.json checked: ties the report to its build.
    manifest_sha256: str | None = None

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[Failure]:
        return [f for c in self.checks for f in c.failures]

    def check(self, name: str) -> CheckResult:
        """The row called ``name``; KeyError when there is none."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"no check {name!r}; the report has {[c.name for c in self.checks]}")

    def summary(self) -> str:
        """One line: passed, or how many checks failed, the engines that are not installed
        and the first other failure."""
        failed = [c for c in self.checks if not c.passed]
        if not failed:
            return f"all {len(self.checks)} checks passed ({self.samples} configurations)"
        text = f"{len(failed)} of {len(self.checks)} checks failed ({len(self.failures)} failures)"
        if self.missing_engines:
            text += "; engines not installed: " + ", ".join(
                f"{name} ({install})" for name, install in sorted(self.missing_engines.items())
            )
        engine_rows = {ENGINE_ELEMENT + name for name in self.missing_engines}
        others = [f for f in self.failures if f.element not in engine_rows]
        if others:
            text += f"; first: {others[0].text()}"
        return text

    def table(self) -> str:
        """The terminal table: check, worst error, tolerance, pass/fail."""
        rows = [("check", "worst error", "tolerance", "result")]
        for c in self.checks:
            rows.append((c.name, _figure(c.worst, c), _figure(c.tolerance, c),
                         "pass" if c.passed else "FAIL"))  # fmt: skip
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        lines = []
        for k, row in enumerate(rows):
            lines.append(
                "  ".join(
                    cell.ljust(w) if i in (0, 3) else cell.rjust(w)
                    for i, (cell, w) in enumerate(zip(row, widths, strict=True))
                ).rstrip()
            )
            if k == 0:
                lines.append("  ".join("-" * w for w in widths))
        verdict = "PASSED" if self.passed else "FAILED"
        lines.append(f"{verdict}: {self.summary()}")
        return "\n".join(lines)

    def failure_lines(self, limit: int = SHOWN_FAILURES) -> list[str]:
        shown = [f"  {f.text()}" for f in self.failures[:limit]]
        more = len(self.failures) - limit
        if more > 0:
            where = self.json_path.name if self.json_path else VALIDATION_NAME
            shown.append(f"  ... and {more} more (all in {where})")
        return shown

    def as_dict(self) -> dict:
        return {
            "format_version": FORMAT_VERSION,
            "tool": "meii-model validate",
            "version": __version__,
            "manifest_sha256": self.manifest_sha256,
            "arm": self.arm,
            "robot_name": self.robot_name,
            "samples": self.samples,
            "seed": self.seed,
            "passed": self.passed,
            "missing_engines": dict(sorted(self.missing_engines.items())),
            "summary": self.summary(),
            "checks": [c.as_dict() for c in self.checks],
            "configurations": json_ready(self.configurations),
            "units": {"position": "m", "rotation": "rad", "q": "rad (revolute), m (prismatic)"},
        }

    def to_bytes(self) -> bytes:
        """``validation.json``: sorted keys, indent 2, final newline; the same inputs give
        the same bytes."""
        text = json.dumps(self.as_dict(), sort_keys=True, indent=2, allow_nan=False)
        return (text + "\n").encode("utf-8")


def _figure(value: float, check: CheckResult) -> str:
    if check.counted:
        return f"{int(value)} {check.unit}"
    if value == 0 or not math.isfinite(value):
        return f"{value:g} {check.unit}"
    return f"{value:.2e} {check.unit}"


def json_number(value) -> float | None:
    """A JSON number; NaN and infinities (a failed computation) become null."""
    x = float(value)
    return x if math.isfinite(x) else None


def json_ready(value):
    """Numpy arrays and scalars as lists and floats, recursively; non-finite as null; a
    Table 7 label as a key becomes the manifest's frame key ("4'" -> "4p")."""
    if isinstance(value, dict):
        return {_FRAME_KEYS.get(str(k), str(k)): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return json_number(value)
    return value


__all__ = [
    "CheckResult", "FORMAT_VERSION", "Failure", "VALIDATION_NAME", "ValidationReport",
    "check_id", "count_check", "describe_q", "json_ready",
]  # fmt: skip
