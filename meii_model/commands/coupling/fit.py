"""Fitting the exo to the arm: the passive settings that put the exo's axes on the arm's.

Unknowns: the passive settings q1-q5 and q18 within their ranges (``subject.FIELD_RANGES``)
and the exo's neutral elbow q6 and forearm q8 within the hardware limits; the neutral wrist
(alpha, beta, xc) stays the subject file's. Residuals, at the human's reference pose, with
angles weighted by :data:`ANGLE_WEIGHT` (m per rad):

- the exo's elbow axis on the human's elbow flexion axis (same sense: both flex positive);
- the exo's forearm axis (x4, distal) on the human's pronation/supination axis;
- the handle (frame 14's origin) on the grip point;
- the exo's wrist-flexion axis (alpha) along the human's (the handle's long axis across the
  palm), which sets q8.

scipy.optimize.least_squares (trust-region reflective, bounds) from the cart heading 0, then
90, -90 and 180 deg while no start has fitted well (:data:`GOOD_COST`); the best is kept.
The residual misalignment is reported per joint pair (:func:`misalignment`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from meii_model.commands.coupling.exo import ExoAxes
from meii_model.commands.coupling.geometry import Axis, axis_angle, line_distance
from meii_model.commands.coupling.human import HumanArm
from meii_model.commands.coupling.options import ROLES
from meii_model.robot.model import RobotModel
from meii_model.robot.subject import FIELD_RANGES

ANGLE_WEIGHT = 0.1  # m/rad: 1 deg of axis misalignment weighs as 1.7 mm
UNKNOWNS = ("cart_rotation", "cart_x", "cart_z", "slide_height", "shoulder_abduction",
            "elbow_flexion", "forearm_pronation", "handle_position")  # fmt: skip
#: A fit whose axis lines or grip stay further apart than this is refused: the exo cannot be
#: set up for this arm (m).
REACH_TOLERANCE = 0.01
#: A least-squares cost (half the sum of squared residuals, m^2) below which no further start
#: is tried: the residual vector is shorter than 4 REACH_TOLERANCE (a start on a wrong branch,
#: the exo turned away from the arm, ends at tens of centimetres).
GOOD_COST = 0.5 * (4 * REACH_TOLERANCE) ** 2


@dataclass(frozen=True)
class Fit:
    values: dict[str, float]  # UNKNOWNS -> SI value
    at_bound: tuple[str, ...]  # unknowns that ended on a bound of their range
    cost: float


def bounds(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    ranges = {**FIELD_RANGES}
    for name in ("elbow_flexion", "forearm_pronation"):
        spec = model.coordinate(name)
        ranges[name] = (spec.lower, spec.upper)
    lower = np.array([ranges[n][0] for n in UNKNOWNS])
    upper = np.array([ranges[n][1] for n in UNKNOWNS])
    return lower, upper


def residuals(exo: ExoAxes, human: HumanArm, frame0: np.ndarray, values: dict[str, float]):
    poses = exo.poses(values)
    axes = {k: _in_ground(a, frame0) for k, a in exo.axes(poses).items()}
    grip = exo.grip(poses) + frame0
    h = human.axes
    w = ANGLE_WEIGHT
    distal = -h["pro_sup"].direction if h["pro_sup"].direction @ human.distal < 0 else (
        h["pro_sup"].direction)  # fmt: skip
    return np.concatenate([
        w * (axes["elbow"].direction - h["elbow"].direction),
        _offset(axes["elbow"], h["elbow"]),
        w * (_distal(axes["pro_sup"], human) - distal),
        _offset(axes["pro_sup"], h["pro_sup"]),
        grip - human.grip_point,
        w * np.cross(axes["wrist_flexion"].direction, h["wrist_flexion"].direction),
    ])  # fmt: skip


def _in_ground(axis: Axis, frame0: np.ndarray) -> Axis:
    return Axis(axis.direction, axis.point + frame0)


def _distal(axis: Axis, human: HumanArm) -> np.ndarray:
    return axis.direction if axis.direction @ human.distal >= 0 else -axis.direction


def _offset(a: Axis, b: Axis) -> np.ndarray:
    """The part of (a's point - b's point) across b: zero when a's point is on line b."""
    d = a.point - b.point
    return d - (d @ b.direction) * b.direction


def fit(exo: ExoAxes, human: HumanArm, frame0: np.ndarray) -> Fit:
    lower, upper = bounds(exo.model)

    def fun(x):
        return residuals(exo, human, frame0, dict(zip(UNKNOWNS, x, strict=True)))

    best = None
    for heading in np.radians([0.0, 90.0, -90.0, 180.0]):
        start = np.clip(np.array([heading, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0]), lower, upper)
        result = least_squares(fun, start, bounds=(lower, upper), x_scale="jac",
                               xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)  # fmt: skip
        if best is None or result.cost < best.cost - 1e-15:
            best = result
        if best.cost < GOOD_COST:  # the usual case: the first heading finds it
            break
    x = best.x
    span = upper - lower
    at_bound = tuple(n for n, v, lo, hi, s in zip(UNKNOWNS, x, lower, upper, span, strict=True)
                     if min(v - lo, hi - v) <= 1e-6 * s)  # fmt: skip
    return Fit(dict(zip(UNKNOWNS, map(float, x), strict=True)), at_bound, float(best.cost))


def misalignment(exo: ExoAxes, human: HumanArm, frame0: np.ndarray, values: dict[str, float]):
    """Per joint pair: the angle between the exo's and the human's axes (deg), the distance
    between the two lines (m), and the sign that maps the exo's positive sense onto the
    human's; and the grip offset (m, vector and length)."""
    poses = exo.poses(values)
    axes = {k: _in_ground(a, frame0) for k, a in exo.axes(poses).items()}
    pairs = {}
    for role in ROLES:
        a, b = axes[role], human.axes[role]
        pairs[role] = {
            "angle_deg": math.degrees(axis_angle(a, b)),
            "distance_m": line_distance(a, b),
            "sign": 1 if a.direction @ b.direction >= 0 else -1,
            "exo_axis": a,
        }
    grip = exo.grip(poses) + frame0 - human.grip_point
    return pairs, grip
