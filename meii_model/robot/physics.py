"""The robot as a simulated body: hard stops, and Table 2's friction in the forms the formats
can hold. Writers translate these; they compute nothing themselves.

- :func:`hard_stops`: spring-dampers at the actuated joints' limits (the hardware facts, the
  model's ranges of q6, q8, q12-q14), with the stiffness and damping of the MAHI lab's
  simulator, ``K = 20000`` (N m/rad, N/m) and ``B = 100`` (N m s/rad, N s/m), acting only
  beyond the limit and only pushing (:meth:`HardStop.force`): the law every engine holds.
- The friction law itself is the model's (:class:`meii_model.robot.model.FrictionSpec`, Table 2):
  ``-(b v + s sat(v / v0))`` about the elbow q6, the forearm q8, and the RPS wrist variables
  alpha (flexion) and beta (deviation). alpha and beta are not coordinates of the serial
  chain (Table 6); :func:`wrist_body` is the auxiliary body whose joint coordinates *are*
  the RPS variables of Eq. 4, ``5T13 = Trans(xc, yc, zc) R_Y(alpha) R_Z(beta) R_X(gamma)``,
  welded to the ring: the .osim and the MJCF carry the wrist rows on its alpha and beta,
  exactly. A format with per-joint friction only (URDF ``<dynamics>``), or a build made with
  ``--wrist-friction rails``, gets :func:`rail_friction`, one row of the same law per rail:
  with ``J = d(alpha, beta) / d(l1, l2, l3)`` at the level wrist with all rails at 0.12 m
  (the velocity map rho*, Eq. 12), rail i gets ``b_i = sum_rows b J_row,i^2``, ``s_i =
  sum_rows s |J_row,i|`` and one ramp ``v0_i`` with the rows' slope at rest: exact whenever
  one rail moves alone at that pose (outside the rows' ramps; docs/opensim.md measures the
  rest). The .osim, the MJCF and the URDF's ``<dynamics damping friction>``
  (:func:`urdf_dynamics`, the unsmoothed limit) all carry these rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from meii_model.kinematics.rps import FORWARD, VARIABLE_INDEX, velocity_map
from meii_model.kinematics.serial import (
    ACTUATED,
    PRISMATIC,
    REVOLUTE,
    JointSpec,
    ring_attachment_points,
)
from meii_model.params import FRICTION_SMOOTHING_VELOCITY, ZERO_SNAP
from meii_model.robot.model import (
    MIRROR,
    FrictionSpec,
    Inertial,
    RobotModel,
    mirror_axis,
)

#: Hard-stop stiffness of the MAHI lab's simulator (hardware facts): N m/rad or N/m.
STOP_STIFFNESS = 20000.0
#: Hard-stop damping of the lab's simulator: N m s/rad or N s/m, applied beyond the limit only.
STOP_DAMPING = 100.0
#: Width over which a stop's stiffness and damping rise from 0 to K and B beyond the limit
#: (this project's choice): keeps the force continuous for OpenSim's integrators, and is
#: small beside what a stop yields under the effort limits (10 N m / K = 5e-4 rad, 50 N / K =
#: 2.5 mm) so that the stop is the plain spring-damper MuJoCo's limits hold (they cannot
#: ramp): a 0.05 deg / 0.05 mm ramp made the engines' drops differ by 2.8 mm (docs/mujoco.md).
STOP_TRANSITION = {"revolute": 1e-5, "prismatic": 1e-6}
#: The serial coordinates the rails are (q12-q14): where the wrist rows' equivalents go.
RAILS = ("rail1_translation", "rail2_translation", "rail3_translation")
#: The RPS variables that carry friction of their own (Table 2's wrist rows).
RPS_FRICTION_VARIABLES = ("alpha", "beta")


def smooth_step(x):
    """``10x^3 - 15x^4 + 6x^5`` on x clipped to [0, 1] (OpenSim's CoordinateLimitForce ramp)."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


@dataclass(frozen=True)
class HardStop:
    """A spring-damper stop at both limits of one coordinate (SI units).

    Beyond the upper limit by ``r = q - upper`` it pushes back with ``E(r) max(0, K r + B v)``
    (v the coordinate's rate), beyond the lower one by ``r = lower - q`` with
    ``E(r) max(0, K r - B v)``; ``E`` rises from 0 to 1 over :attr:`transition`
    (:func:`smooth_step`). A stop only pushes: on the way out its damping never pulls the
    joint back in, as a real bumper's, and as MuJoCo's limits (which can only push) hold it.
    """

    coordinate: str
    kind: str  # revolute or prismatic
    lower: float
    upper: float
    stiffness: float
    damping: float
    transition: float

    def engagement(self, q):
        """0 within the range, rising to 1 over :attr:`transition` beyond either limit."""
        q = np.asarray(q, dtype=float)
        return (smooth_step((q - self.upper) / self.transition)
                + smooth_step((self.lower - q) / self.transition))  # fmt: skip

    def force(self, q, velocity):
        """The stop's generalized force (N m or N) at ``q`` moving at ``velocity``."""
        q, v = np.asarray(q, dtype=float), np.asarray(velocity, dtype=float)
        k, b = self.stiffness, self.damping
        up = smooth_step((q - self.upper) / self.transition)
        low = smooth_step((self.lower - q) / self.transition)
        return (-up * np.maximum(0.0, k * (q - self.upper) + b * v)
                + low * np.maximum(0.0, k * (self.lower - q) - b * v))  # fmt: skip

    def potential_energy(self, q):
        """The spring's energy (J) at ``q``: ``integral of K E(s) s ds`` over the penetration."""
        q = np.asarray(q, dtype=float)
        r = np.maximum(q - self.upper, 0.0) + np.maximum(self.lower - q, 0.0)
        w = self.transition
        x = np.minimum(r / w, 1.0)
        ramp = self.stiffness * w * w * (2 * x**5 - 2.5 * x**6 + 6 * x**7 / 7)
        return ramp + 0.5 * self.stiffness * (r * r - w * w) * (r > w)


def hard_stops(model: RobotModel) -> tuple[HardStop, ...]:
    """One stop per actuated coordinate (q6, q8, q12-q14) at the model's range of it, which
    is the hardware facts' position limits (``params.ACTUATED``)."""
    return tuple(
        HardStop(c.name, c.kind, c.lower, c.upper, STOP_STIFFNESS, STOP_DAMPING,
                 STOP_TRANSITION[c.kind])  # fmt: skip
        for c in model.coordinates
        if c.role == ACTUATED
    )


def stop_expression(stop: HardStop, fmt) -> str:
    """:meth:`HardStop.force` as an OpenSim (Lepton) expression in ``q`` and ``qdot``."""
    k, b, w = fmt(stop.stiffness), fmt(stop.damping), fmt(stop.transition)
    up, low = fmt(stop.upper), fmt(stop.lower)

    def ramp(r: str) -> str:
        x = f"min(1,max(0,({r})/{w}))"
        return f"{x}^3*(10-15*{x}+6*{x}^2)"

    return (f"-{ramp(f'q-{up}')}*max(0,{k}*(q-{up})+{b}*qdot)"
            f"+{ramp(f'{low}-q')}*max(0,{k}*({low}-q)-{b}*qdot)")  # fmt: skip


def coordinate_friction(model: RobotModel) -> tuple[FrictionSpec, ...]:
    """The rows of the model's friction that act on a coordinate of the serial chain."""
    names = {c.name for c in model.coordinates}
    return tuple(f for f in model.friction if f.variable in names)


def rps_friction(model: RobotModel) -> tuple[FrictionSpec, ...]:
    """The rows that act on RPS wrist variables (alpha, beta): Table 2's wrist rows."""
    return tuple(f for f in model.friction if f.variable in RPS_FRICTION_VARIABLES)


def friction_expression(row: FrictionSpec, fmt) -> str:
    """A row as an OpenSim expression in ``qdot``: ``-b*qdot-s*min(1,max(-1,qdot/v0))``."""
    return (f"-{fmt(row.viscous)}*qdot-{fmt(row.static)}"
            f"*min(1,max(-1,qdot/{fmt(row.smoothing_velocity)}))")  # fmt: skip



# --------------------------------------------------------------------------------------
# The wrist's friction, exactly: an auxiliary body on the RPS variables, welded to the ring.

#: The auxiliary body's name in the .osim and the MJCF.
WRIST_BODY = "wrist_rps"
#: Its joints' variables in chain order: ``5T13 = Trans(xc, yc, zc) R_Y(alpha) R_Z(beta)
#: R_X(gamma)`` (Eq. 1), each about (along) an axis of frame 5.
WRIST_VARIABLES = ("xc", "yc", "zc", "alpha", "beta", "gamma")
_WRIST_AXES = {"xc": (PRISMATIC, 0), "yc": (PRISMATIC, 1), "zc": (PRISMATIC, 2),
               "alpha": (REVOLUTE, 1), "beta": (REVOLUTE, 2), "gamma": (REVOLUTE, 0)}
#: The share of the ring's mass properties (frame 13, Section 4) the auxiliary body carries,
#: this project's choice: the ring keeps the rest, so the two together are the paper's ring
#: (docs/opensim.md measures the effect on M and G). A body with a tenth of the ring's
#: inertia keeps MuJoCo's weld stiff (its softness scales with the inverse inertia) and
#: OpenSim's articulated inertias well conditioned; measured, 1% and 50% give the same drops.
WRIST_MASS_FRACTION = 0.1
#: The weld that ties the auxiliary body to the ring.
WRIST_WELD = "wrist_rps_weld"
#: The auxiliary coordinates' ranges: generous envelopes (never reached by a working-mode
#: assembly of the wrist) that no engine enforces; alpha, beta, gamma in rad, xc, yc, zc in m.
WRIST_RANGES = {"xc": (-0.2, 0.2), "yc": (-0.2, 0.2), "zc": (-0.2, 0.2),
                "alpha": (-math.pi / 2, math.pi / 2), "beta": (-math.pi / 2, math.pi / 2),
                "gamma": (-math.pi / 2, math.pi / 2)}  # fmt: skip
#: The role an auxiliary coordinate has in the manifest.
AUXILIARY = "auxiliary"


def wrist_coordinate(variable: str) -> str:
    """The auxiliary coordinate of an RPS variable: ``wrist_alpha``, ..."""
    return f"wrist_{variable}"


#: The auxiliary coordinates in joint order.
WRIST_COORDINATES = tuple(wrist_coordinate(v) for v in WRIST_VARIABLES)


@dataclass(frozen=True)
class AuxiliaryCoordinate:
    """One joint coordinate of the auxiliary wrist body: an RPS variable of Eq. 4, not a
    coordinate of Table 6 (SI units)."""

    name: str
    variable: str  # alpha, beta, gamma, xc, yc, zc
    kind: str
    lower: float
    upper: float
    default: float

    @property
    def unit(self) -> str:
        return "m" if self.kind == PRISMATIC else "rad"

    @property
    def description(self) -> str:
        return (f"auxiliary: the RPS variable {self.variable} of Eq. 4 (the wrist ring's pose in "
                "frame 5), a joint coordinate of the body welded to the ring that carries "
                "Table 2's wrist friction")  # fmt: skip


@dataclass(frozen=True, eq=False)
class WristBody:
    """The auxiliary body that carries Table 2's wrist rows exactly (docs/opensim.md).

    It hangs from frame 5's body (``parent``) by ``joints``, one per RPS variable in
    :data:`WRIST_VARIABLES` order through massless links, so that its frame is
    ``5T13(xc, yc, zc, alpha, beta, gamma)``: the ring's pose with its origin at the RPS ring
    centre, which is ``centre`` (m) in frame 13 (4.2e-10 m from the ring's origin, errata
    11). A weld holds it there, so its coordinates are the RPS variables of the motion.
    ``inertial`` (in its frame) is :data:`WRIST_MASS_FRACTION` of the ring's mass and inertia
    about the ring's COM, ``ring_inertial`` the ring's remainder: together, the paper's ring.
    ``friction`` are the model's wrist rows, on the coordinates ``wrist_alpha``, ``wrist_beta``.
    """

    name: str
    parent: str
    ring: str
    joints: tuple[JointSpec, ...]
    inertial: Inertial
    ring_inertial: Inertial
    centre: np.ndarray
    coordinates: tuple[AuxiliaryCoordinate, ...]
    friction: tuple[FrictionSpec, ...]
    weld: str = WRIST_WELD

    def coordinate(self, variable: str) -> AuxiliaryCoordinate:
        return next(c for c in self.coordinates if c.variable == variable)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)


def ring_centre(model: RobotModel) -> np.ndarray:
    """The RPS ring centre (Eq. 1) in frame 13, m: ``B_1 - 13b_1`` with bearing 1 ``B_1``
    where the serial chain puts frame 12 (through ``12_13T``), as the closures are placed."""
    mount = model.joint("wrist_ring_mount").origin
    bearing1 = -(mount[:3, :3] * mount[:3, 3][:, None]).sum(axis=0)
    b1 = ring_attachment_points(model.params.kin)[0]
    return bearing1 - (MIRROR @ b1 if model.arm == "left" else b1)


def wrist_values(q) -> np.ndarray:
    """The auxiliary coordinates (N, 6) in :data:`WRIST_VARIABLES` order at coordinates q
    (N, 18): the RPS variables of q9..q17 (``serial_map.rps_from_serial``). The mirror keeps
    coordinate values, so these serve either arm."""
    from meii_model.kinematics.serial import as_q
    from meii_model.kinematics.serial_map import rps_from_serial

    qp = rps_from_serial(as_q(q)[:, 8:17])
    return qp[:, [VARIABLE_INDEX[v] for v in WRIST_VARIABLES]]


def wrist_body(model: RobotModel) -> WristBody:
    """The auxiliary wrist body of ``model`` (see :class:`WristBody`)."""
    bodies = model.frame_bodies
    base, ring = bodies["5"], bodies["13"]
    full = model.body(ring).inertial
    share = WRIST_MASS_FRACTION
    centre = ring_centre(model)
    inertial = Inertial(share * full.mass, full.com - centre, share * full.inertia)
    remainder = Inertial((1.0 - share) * full.mass, full.com.copy(), (1.0 - share) * full.inertia)
    joints, parent = [], base
    neutral = wrist_values(model.default_q)[0]
    coordinates = []
    for k, variable in enumerate(WRIST_VARIABLES):
        kind, slot = _WRIST_AXES[variable]
        axis = np.eye(3)[slot]
        if model.arm == "left":
            axis = mirror_axis(kind, axis)
        name = wrist_coordinate(variable)
        child = WRIST_BODY if k == len(WRIST_VARIABLES) - 1 else f"{name}_link"
        joints.append(JointSpec(name, parent, child, kind, np.eye(4), axis, name))
        lower, upper = WRIST_RANGES[variable]
        default = float(neutral[k]) if abs(neutral[k]) >= ZERO_SNAP else 0.0  # round-off
        coordinates.append(AuxiliaryCoordinate(name, variable, kind, lower, upper, default))
        parent = child
    friction = tuple(
        FrictionSpec(row.direction, wrist_coordinate(row.variable), row.viscous, row.static,
                     row.smoothing_velocity)
        for row in rps_friction(model)
    )  # fmt: skip
    return WristBody(WRIST_BODY, base, ring, tuple(joints), inertial, remainder, centre,
                     tuple(coordinates), friction)  # fmt: skip


# --------------------------------------------------------------------------------------
# The wrist's friction on the rails: the per-rail equivalent.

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


def rail_friction(model: RobotModel) -> tuple[FrictionSpec, ...]:
    """Table 2's wrist rows as one friction row per rail (see the module docstring), the law
    every format carries in a per-rail build: ``F_i = -(b_i v + s_i sat(v / v0_i))`` with,
    for ``J = d(alpha, beta) / d(l1, l2, l3)`` at :data:`REFERENCE_RAILS`, ``b_i = sum_rows
    b J_row,i^2``, ``s_i = sum_rows s |J_row,i|`` and ``v0_i`` such that the slope at rest
    ``s_i / v0_i`` is the rows' own through the map, ``sum_rows s |J_row,i| / (v0 /
    |J_row,i|)``. Exact for one rail moving alone at that pose below every row's ramp and
    beyond them all; ``direction`` is ``"wrist"``, ``variable`` the rail's coordinate."""
    rows = rps_friction(model)
    if not rows:
        return ()
    jac = np.abs(wrist_jacobian(model))
    out = []
    for i, rail in enumerate(RAILS):
        gains = jac[:, i]
        viscous = float(sum(f.viscous * g * g for f, g in zip(rows, gains, strict=True)))
        terms = [(float(f.static * g), float(f.smoothing_velocity / g))
                 for f, g in zip(rows, gains, strict=True) if g > 0.0]  # fmt: skip
        static = float(sum(s for s, _ in terms))
        slope = float(sum(s / v0 for s, v0 in terms))
        smoothing = static / slope if slope > 0.0 else FRICTION_SMOOTHING_VELOCITY
        out.append(FrictionSpec("wrist", rail, viscous, static, smoothing))
    return tuple(out)


def urdf_dynamics(model: RobotModel) -> dict[str, tuple[float, float]]:
    """coordinate -> (damping, friction) for URDF's ``<dynamics>``: viscous and Coulomb
    magnitude. The elbow and forearm rows exactly and the rails' rows of
    :func:`rail_friction` (URDF's Coulomb term is the unsmoothed limit of ``s sat(v / v0)``)."""
    out = {row.variable: (row.viscous, row.static) for row in coordinate_friction(model)}
    out.update({row.variable: (row.viscous, row.static) for row in rail_friction(model)})
    return out


__all__ = [
    "AUXILIARY", "RAILS", "REFERENCE_RAILS", "RPS_FRICTION_VARIABLES", "STOP_DAMPING",
    "STOP_STIFFNESS", "STOP_TRANSITION", "WRIST_BODY", "WRIST_COORDINATES",
    "WRIST_MASS_FRACTION", "WRIST_RANGES", "WRIST_VARIABLES", "WRIST_WELD",
    "AuxiliaryCoordinate", "HardStop", "WristBody",
    "coordinate_friction", "friction_expression", "hard_stops",
    "rail_friction", "reference_rps", "ring_centre", "rps_friction",
    "smooth_step", "stop_expression", "urdf_dynamics", "wrist_body", "wrist_coordinate",
    "wrist_jacobian", "wrist_values",
]  # fmt: skip
