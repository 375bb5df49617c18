"""The configurations a validation checks: seeded, across the range of motion.

A configuration is assembled from the *free* coordinates (:data:`FREE`: the passive ones
q1-q5, q7, q18 and the elbow and forearm q6, q8, each in its range) and a wrist pose
(alpha, beta, xc in :func:`wrist_ranges`): :func:`solve_rps` solves the wrist, and the pose
is kept only when it says OK (reachable, rails in travel, the working assembly mode) and
every coordinate lies in its range; q9-q17 come from :func:`serial_from_rps` (q9-q11 =
theta_i - pi/2, q12-q14 = l_i, q15-q17 by the paper's atan2 formulas). The ranges come
from a model, a manifest (:func:`manifest_ranges`) or a mapping name -> (lower, upper).

:func:`sample_configurations` draws with ``numpy.random.default_rng(seed)``: the free
coordinates uniform in their ranges, alpha and beta uniform in +-30 deg (Table 4's
extremes) and xc uniform over the ring positions the level wrist reaches within rail travel
(:func:`feasible_xc`), in fixed-size batches until there are N, so the same seed always
gives the same configurations. :func:`assemble_q` is the same assembly for one
configuration whose values were drawn elsewhere (the tests draw them with hypothesis).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from meii_model.errors import InputError
from meii_model.kinematics.rps import Status, solve_inverse, solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX, COORDINATES, DEPENDENT
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.robot.model import RobotModel

#: Table 4's extremes of wrist flexion (alpha) and deviation (beta).
WRIST_ANGLE = math.radians(30.0)
#: Draws per batch, as a multiple of the samples still missing (about half are kept).
BATCH_FACTOR = 3
MAX_BATCHES = 100
RAIL = "rail1_translation"
#: The coordinates drawn directly, in the order q1..q18: every one but the wrist's (q9-q17).
FREE: tuple[str, ...] = tuple(
    c.name for c in COORDINATES if c.role != DEPENDENT and not c.name.startswith("rail")
)
WRIST = slice(8, 17)  # q9-q17

Ranges = dict[str, tuple[float, float]]


def feasible_xc(rail_upper: float) -> tuple[float, float]:
    """(0, xc_max): the level wrist has l = sqrt(xc^2 + d^2) on every rail (hardware
    facts), so xc_max = sqrt(l_max^2 - l(0)^2) with l(0) = d from the closed form."""
    rail_at_zero = float(solve_inverse(0.0, 0.0, 0.0)[0, 3])
    return 0.0, math.sqrt(rail_upper**2 - rail_at_zero**2)


def manifest_ranges(manifest: dict) -> Ranges:
    """Coordinate name -> (lower, upper) from a manifest's ``coordinates``."""
    try:
        return {c["name"]: (float(c["range"][0]), float(c["range"][1]))
                for c in manifest["coordinates"]}  # fmt: skip
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise InputError(f"manifest.json coordinates: not a list of named ranges ({exc})") from None


def coordinate_ranges(source: RobotModel | Mapping[str, Sequence[float]]) -> Ranges:
    """Coordinate name -> (lower, upper) of a model, or of a mapping of ranges."""
    if isinstance(source, RobotModel):
        return {c.name: (float(c.lower), float(c.upper)) for c in source.coordinates}
    return {name: (float(lower), float(upper)) for name, (lower, upper) in source.items()}


def _checked(source) -> Ranges:
    ranges = coordinate_ranges(source)
    missing = [name for name in (*FREE, RAIL) if name not in ranges]
    if missing:
        raise InputError(f"manifest.json coordinates: no range for {', '.join(missing)}")
    return ranges


def free_ranges(source) -> Ranges:
    """The free coordinates (:data:`FREE`) and their ranges, from a model or a mapping of
    ranges (InputError when one of them, or the rail's, is missing)."""
    ranges = _checked(source)
    return {name: ranges[name] for name in FREE}


def wrist_ranges(source, min_xc: float = 0.0) -> dict[str, tuple[float, float]]:
    """The wrist pose's ranges: alpha, beta within +-30 deg and xc from ``min_xc`` up to
    where the level wrist reaches the top of the rails (:func:`feasible_xc`)."""
    rail_upper = _checked(source)[RAIL][1]
    return {"alpha": (-WRIST_ANGLE, WRIST_ANGLE), "beta": (-WRIST_ANGLE, WRIST_ANGLE),
            "xc": (float(min_xc), feasible_xc(rail_upper)[1])}  # fmt: skip


def _assemble(ranges: Ranges, free: np.ndarray, wrist: np.ndarray):
    """q (N, 18) from free values (N, len(FREE)) and wrist poses (N, 3), and which rows
    (N,) are configurations: wrist solved OK and every coordinate in its range."""
    q = np.zeros((len(free), 18))
    q[:, [COORDINATE_INDEX[name] for name in FREE]] = free
    solution = solve_rps(wrist)
    ok = solution.status == Status.OK
    q[ok, WRIST] = serial_from_rps(solution.q[ok])
    for name, (lower, upper) in ranges.items():
        column = q[:, COORDINATE_INDEX[name]]
        ok &= (lower <= column) & (column <= upper)
    return q, ok


def assemble_q(source, free_values, wrist) -> np.ndarray | None:
    """q (18,) of one configuration, or None when the model cannot take it (the wrist pose
    unreachable, or a coordinate outside its range). ``source``: a model or a mapping of
    ranges; ``free_values``: free coordinate name -> value (the others 0), or the values of
    :data:`FREE` in order; ``wrist``: (alpha, beta, xc) rad, rad, m."""
    ranges = _checked(source)
    if isinstance(free_values, Mapping):
        unknown = sorted(set(free_values) - set(FREE))
        if unknown:
            raise ValueError(f"{', '.join(unknown)}: not free coordinates ({', '.join(FREE)})")
        free = [float(free_values.get(name, 0.0)) for name in FREE]
    else:
        free = [float(v) for v in free_values]
        if len(free) != len(FREE):
            raise ValueError(f"{len(free)} free values; expected {len(FREE)} ({', '.join(FREE)})")
    q, ok = _assemble(ranges, np.array([free]), np.array([wrist], dtype=float))
    return q[0] if ok[0] else None


#: The most configurations one validation checks: each engine holds every link's pose at
#: every configuration (about 2.5 kB each), so memory grows with the samples.
MAX_SAMPLES = 20_000


def sample_configurations(manifest: dict, samples: int, seed: int) -> np.ndarray:
    """q (samples, 18): ``samples`` seeded configurations across the range of motion."""
    if not 1 <= samples <= MAX_SAMPLES:
        raise InputError(f"--samples {samples}: allowed 1 .. {MAX_SAMPLES}")
    if seed < 0:
        raise InputError(f"--seed {seed}: must be a non-negative integer")
    rng = np.random.default_rng(seed)
    ranges = manifest_ranges(manifest)
    free = free_ranges(ranges)
    wrist = wrist_ranges(ranges)
    kept: list[np.ndarray] = []
    count = 0
    for _ in range(MAX_BATCHES):
        if count >= samples:
            break
        batch = BATCH_FACTOR * (samples - count)
        values = np.column_stack([rng.uniform(lower, upper, batch)
                                  for lower, upper in free.values()])  # fmt: skip
        poses = np.column_stack([rng.uniform(*wrist["alpha"], (batch, 2)),
                                 rng.uniform(*wrist["xc"], batch)])  # fmt: skip
        q, ok = _assemble(ranges, values, poses)
        kept.append(q[ok])
        count += int(ok.sum())
    if count < samples:  # pragma: no cover - half of the draws are reachable
        raise RuntimeError(f"only {count} of {samples} wrist poses were reachable")
    return np.concatenate(kept)[:samples]


__all__ = [
    "FREE", "WRIST_ANGLE", "assemble_q", "coordinate_ranges", "feasible_xc", "free_ranges",
    "manifest_ranges", "sample_configurations", "wrist_ranges",
]  # fmt: skip
