"""The configurations a validation checks: seeded, across the range of motion.

With ``numpy.random.default_rng(seed)``:

- the passive coordinates (q1-q5, q7, q18) and the elbow and forearm (q6, q8) are uniform in
  the manifest's ranges;
- the wrist: alpha, beta uniform in +-30 deg (Table 4's extremes) and xc uniform in its
  feasible range, the ring positions the level wrist reaches within rail travel
  (:func:`feasible_xc`); a draw is kept only when :func:`solve_rps` says OK (reachable, rails
  in travel, the working assembly mode), and more are drawn until there are N;
- q9-q17 from :func:`serial_from_rps` (q9-q11 = theta_i - pi/2, q12-q14 = l_i, q15-q17 by the
  paper's atan2 formulas).

Draws come in fixed-size batches, so the same seed always gives the same configurations.
"""

from __future__ import annotations

import math

import numpy as np

from meii_model.errors import InputError
from meii_model.kinematics.rps import Status, solve_inverse, solve_rps
from meii_model.kinematics.serial import COORDINATE_INDEX, COORDINATES, DEPENDENT
from meii_model.kinematics.serial_map import serial_from_rps

#: Table 4's extremes of wrist flexion (alpha) and deviation (beta).
WRIST_ANGLE = math.radians(30.0)
#: Draws per batch, as a multiple of the samples still missing (about half are kept).
BATCH_FACTOR = 3
MAX_BATCHES = 100
RAIL = "rail1_translation"


def feasible_xc(rail_upper: float) -> tuple[float, float]:
    """(0, xc_max): the level wrist has l = sqrt(xc^2 + d^2) on every rail (hardware
    facts), so xc_max = sqrt(l_max^2 - l(0)^2) with l(0) = d from the closed form."""
    rail_at_zero = float(solve_inverse(0.0, 0.0, 0.0)[0, 3])
    return 0.0, math.sqrt(rail_upper**2 - rail_at_zero**2)


def _manifest_ranges(manifest: dict) -> dict[str, tuple[float, float]]:
    try:
        return {c["name"]: (float(c["range"][0]), float(c["range"][1]))
                for c in manifest["coordinates"]}  # fmt: skip
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise InputError(f"manifest.json coordinates: not a list of named ranges ({exc})") from None


def _free_ranges(manifest: dict) -> dict[str, tuple[float, float]]:
    """Coordinates drawn directly: every one but the wrist's (q9-q17)."""
    ranges = _manifest_ranges(manifest)
    free = [c.name for c in COORDINATES if c.role != DEPENDENT and not c.name.startswith("rail")]
    missing = [name for name in free + [RAIL] if name not in ranges]
    if missing:
        raise InputError(f"manifest.json coordinates: no range for {', '.join(missing)}")
    return {name: ranges[name] for name in free}


def sample_configurations(manifest: dict, samples: int, seed: int) -> np.ndarray:
    """q (samples, 18): ``samples`` seeded configurations across the range of motion."""
    if samples < 1:
        raise InputError(f"--samples {samples}: must be at least 1")
    if seed < 0:
        raise InputError(f"--seed {seed}: must be a non-negative integer")
    rng = np.random.default_rng(seed)
    free = _free_ranges(manifest)
    xc_range = feasible_xc(_manifest_ranges(manifest)[RAIL][1])
    kept: list[np.ndarray] = []
    count = 0
    for _ in range(MAX_BATCHES):
        if count >= samples:
            break
        batch = BATCH_FACTOR * (samples - count)
        q = np.zeros((batch, 18))
        for name, (lower, upper) in free.items():
            q[:, COORDINATE_INDEX[name]] = rng.uniform(lower, upper, batch)
        wrist = np.column_stack(
            [rng.uniform(-WRIST_ANGLE, WRIST_ANGLE, (batch, 2)), rng.uniform(*xc_range, batch)]
        )
        solution = solve_rps(wrist)
        ok = solution.status == Status.OK
        q[ok, 8:17] = serial_from_rps(solution.q[ok])
        kept.append(q[ok])
        count += int(ok.sum())
    if count < samples:  # pragma: no cover - half of the draws are reachable
        raise RuntimeError(f"only {count} of {samples} wrist poses were reachable")
    return np.concatenate(kept)[:samples]


__all__ = ["WRIST_ANGLE", "feasible_xc", "sample_configurations"]
