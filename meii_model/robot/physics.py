"""The robot as a simulated body: hard stops, and Table 2's friction per joint where a format
can only hold per-joint terms. Writers translate these; they compute nothing themselves.

- :func:`hard_stops`: spring-dampers at the actuated joints' limits (the hardware facts, the
  model's ranges of q6, q8, q12-q14), with the stiffness and damping of the MAHI lab's
  simulator, ``K = 20000`` (N m/rad, N/m) and ``B = 100`` (N m s/rad, N s/m), acting only
  beyond the limit.
- The friction law itself is the model's (:class:`meii_model.robot.model.FrictionSpec`, Table 2):
  ``-(b v + s tanh(v / v0))`` about the elbow q6, the forearm q8, and the RPS wrist variables
  alpha (flexion) and beta (deviation). alpha and beta are not coordinates of the serial
  chain, so a format with per-joint friction only (URDF ``<dynamics>``, an OpenSim
  ExpressionBasedCoordinateForce) cannot hold the wrist rows exactly. :func:`rail_friction`
  gives the best per-rail equivalent: with ``J = d(alpha, beta) / d(l1, l2, l3)`` at the
  level wrist with all rails at 0.12 m (the velocity map rho*, Eq. 12), rail i gets
  ``b_i = sum_rows b J_row,i^2`` and the static terms ``s |J_row,i| tanh(v |J_row,i| / v0)``:
  exact whenever one rail moves alone at that pose (docs/opensim.md measures the rest).
  :func:`urdf_dynamics` is what URDF's ``<dynamics damping friction>`` can say of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from meii_model.kinematics.rps import FORWARD, VARIABLE_INDEX, velocity_map
from meii_model.kinematics.serial import ACTUATED, PRISMATIC
from meii_model.robot.model import FrictionSpec, RobotModel

#: Hard-stop stiffness of the MAHI lab's simulator (hardware facts): N m/rad or N/m.
STOP_STIFFNESS = 20000.0
#: Hard-stop damping of the lab's simulator: N m s/rad or N s/m, applied beyond the limit only.
STOP_DAMPING = 100.0
#: Width over which a stop's stiffness and damping rise from 0 to K and B beyond the limit
#: (this project's choice, OpenSim's CoordinateLimitForce ``transition``): keeps the force
#: continuous for the integrator; small beside the 1 deg / 1 mm the stops are held to.
STOP_TRANSITION = {"revolute": math.radians(0.05), "prismatic": 5e-5}
#: The serial coordinates the rails are (q12-q14): where the wrist rows' equivalents go.
RAILS = ("rail1_translation", "rail2_translation", "rail3_translation")
#: The RPS variables that carry friction of their own (Table 2's wrist rows).
RPS_FRICTION_VARIABLES = ("alpha", "beta")


@dataclass(frozen=True)
class HardStop:
    """A spring-damper stop at both limits of one coordinate (SI units)."""

    coordinate: str
    kind: str  # revolute or prismatic
    lower: float
    upper: float
    stiffness: float
    damping: float
    transition: float


    def engagement(self, q):
        """0 within the range, rising to 1 over :attr:`transition` beyond either limit by
        the smooth step ``10x^3 - 15x^4 + 6x^5`` (OpenSim's CoordinateLimitForce)."""
        q = np.asarray(q, dtype=float)

        def step(x):
            x = np.clip(x, 0.0, 1.0)
            return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)

        return step((q - self.upper) / self.transition) + step((self.lower - q) / self.transition)

    def damping_force(self, q, velocity):
        """The stop's damping force (N m or N) at ``q`` moving at ``velocity``."""
        return -self.damping * self.engagement(q) * np.asarray(velocity, dtype=float)


def hard_stops(model: RobotModel) -> tuple[HardStop, ...]:
    """One stop per actuated coordinate (q6, q8, q12-q14) at the model's range of it, which
    is the hardware facts' position limits (``params.ACTUATED``)."""
    return tuple(
        HardStop(c.name, c.kind, c.lower, c.upper, STOP_STIFFNESS, STOP_DAMPING,
                 STOP_TRANSITION[c.kind])  # fmt: skip
        for c in model.coordinates
        if c.role == ACTUATED
    )


def coordinate_friction(model: RobotModel) -> tuple[FrictionSpec, ...]:
    """The rows of the model's friction that act on a coordinate of the serial chain."""
    names = {c.name for c in model.coordinates}
    return tuple(f for f in model.friction if f.variable in names)


def rps_friction(model: RobotModel) -> tuple[FrictionSpec, ...]:
    """The rows that act on RPS wrist variables (alpha, beta): Table 2's wrist rows."""
    return tuple(f for f in model.friction if f.variable in RPS_FRICTION_VARIABLES)


#: Rail lengths (m) of the pose at which the wrist rows are mapped onto the rails: the level
#: wrist at the hardware's neutral rail setting (hardware facts: l1 = l2 = l3 = 0.12 m). A
#: fixed pose, so the per-rail values are the same for every subject, arm and file.
REFERENCE_RAILS = (0.12, 0.12, 0.12)


def reference_rps(model: RobotModel) -> np.ndarray:
    """q' (12,) of Eq. 4 at :data:`REFERENCE_RAILS` (forward kinematics, working mode). The
    mirror keeps coordinate values, so the right arm's kinematics serve either arm."""
    from meii_model.kinematics.rps import solve_rps

    return solve_rps(np.array(REFERENCE_RAILS), given=FORWARD, params=model.params).q[0]


def wrist_jacobian(model: RobotModel, qp: np.ndarray | None = None) -> np.ndarray:
    """``d(v) / d(l1, l2, l3)`` (rows: the variables of :func:`rps_friction`, 3 columns) at
    q' (default: the reference pose, :data:`REFERENCE_RAILS`), from the velocity map rho*
    given the rails (Eq. 12)."""
    qp = reference_rps(model) if qp is None else np.asarray(qp, float)
    rho = velocity_map(qp[None, :], FORWARD, model.params)[0]
    return np.array([rho[VARIABLE_INDEX[f.variable]] for f in rps_friction(model)])


@dataclass(frozen=True)
class RailFriction:
    """The per-rail equivalent of the wrist rows: ``F(v) = -(viscous v + sum_k static_k
    tanh(v / smoothing_k))`` in N for a rail speed v (m/s)."""

    coordinate: str
    viscous: float  # N s/m
    static: tuple[float, ...]  # N, one term per wrist row
    smoothing: tuple[float, ...]  # m/s

    def force(self, velocity):
        v = np.asarray(velocity, dtype=float)
        out = self.viscous * v
        for s, v0 in zip(self.static, self.smoothing, strict=True):
            out = out + s * np.tanh(v / v0)
        return -out


def rail_friction(model: RobotModel) -> tuple[RailFriction, ...]:
    """Table 2's wrist rows as per-rail friction (see the module docstring): exact for one
    rail moving alone at the neutral pose."""
    rows = rps_friction(model)
    jac = np.abs(wrist_jacobian(model))
    out = []
    for i, rail in enumerate(RAILS):
        gains = jac[:, i]
        out.append(RailFriction(
            rail,
            viscous=float(sum(f.viscous * g * g for f, g in zip(rows, gains, strict=True))),
            static=tuple(float(f.static * g) for f, g in zip(rows, gains, strict=True)),
            smoothing=tuple(float(f.smoothing_velocity / g) for f, g in zip(rows, gains,
                                                                            strict=True)),
        ))  # fmt: skip
    return tuple(out)


def urdf_dynamics(model: RobotModel) -> dict[str, tuple[float, float]]:
    """coordinate -> (damping, friction) for URDF's ``<dynamics>``: viscous and Coulomb
    magnitude. The elbow and forearm rows exactly (URDF's Coulomb term is the unsmoothed
    limit of ``s tanh(v / v0)``); the wrist rows as their per-rail equivalents, the Coulomb
    part as the sum of the static terms (their value at speeds well above v0)."""
    out = {row.variable: (row.viscous, row.static) for row in coordinate_friction(model)}
    if rps_friction(model):
        for rail in rail_friction(model):
            out[rail.coordinate] = (rail.viscous, float(sum(rail.static)))
    return out


def rail_static_expression(rail: RailFriction, fmt) -> str:
    """The static part of ``rail`` as an OpenSim expression in ``qdot`` (no whitespace)."""
    terms = [f"{fmt(s)}*tanh(qdot/{fmt(v0)})" for s, v0 in zip(rail.static, rail.smoothing,
                                                                 strict=True)]  # fmt: skip
    return "-(" + "+".join(terms) + ")"


def coordinate_expression(row: FrictionSpec, fmt) -> str:
    """A coordinate row as an OpenSim expression: ``-b*qdot-s*tanh(qdot/v0)``."""
    return (f"-{fmt(row.viscous)}*qdot-{fmt(row.static)}"
            f"*tanh(qdot/{fmt(row.smoothing_velocity)})")  # fmt: skip


def is_prismatic(stop: HardStop) -> bool:
    return stop.kind == PRISMATIC


__all__ = [
    "RAILS", "REFERENCE_RAILS", "RPS_FRICTION_VARIABLES", "STOP_DAMPING", "STOP_STIFFNESS",
    "STOP_TRANSITION", "HardStop", "RailFriction", "coordinate_expression",
    "coordinate_friction", "hard_stops", "is_prismatic", "rail_friction",
    "rail_static_expression", "reference_rps", "rps_friction", "urdf_dynamics",
    "wrist_jacobian",
]  # fmt: skip
