"""Every number the model is built from, each citing where it comes from.

Sources:
- *the paper*: Dunkelberger & McDonald, "Kinematic and Dynamic Modeling of the MAHI Exo-II"
  (2020): Table 5 (kinematic parameters), Section 4 (mass properties), Tables 1-4.
- *errata*: ``docs/errata.md`` (the paper's slips, each checked numerically; item 18: the
  printed inertias are about the frame origins, converted by :func:`inertia_about_com`).
- *hardware*: "MAHI Exo-II control library parameters" (``hardware-facts.md``): joint limits,
  effort and velocity limits, solver conventions.

Values are exactly as printed (no re-rounding), in SI units. Derived parameters
(``a56``, ``alpha5_i``, ...) are properties so that they cannot disagree with their sources.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TWO_PI_3 = 2.0 * math.pi / 3.0


@dataclass(frozen=True)
class KinematicParams:
    """Table 5 of the paper (m, rad). ``a1`` is the ``d1`` of ``2_3T`` (errata 14)."""

    a0: float = 0.5
    a1: float = 0.0604774
    a2: float = 0.13335
    a3: float = 0.0762
    a4: float = 0.159385
    a5: float = 0.0268986
    a6: float = 0.027282
    R: float = 0.1044956  # forearm ring radius
    r: float = 0.052881745  # wrist ring radius
    alpha5: float = 0.094516665
    alpha12: float = 20.0 * math.pi / 180.0
    alpha13: float = 5.0 * math.pi / 180.0
    a7: float = 0.018086622
    a8: float = 0.049692586
    a9: float = 0.0381
    a10: float = 0.062809158
    a41: float = 0.1143
    a42: float = 0.24837205

    @property
    def a56(self) -> float:
        """a56 = a5 - a6 (Table 5); negative, -0.0003834 m (errata 7)."""
        return self.a5 - self.a6

    @property
    def alpha5_i(self) -> tuple[float, float, float]:
        """(alpha5, alpha5', alpha5''): the slider angles around the forearm ring (Table 5)."""
        return (self.alpha5, self.alpha5 - TWO_PI_3, self.alpha5 + TWO_PI_3)

    @property
    def alpha13_i(self) -> tuple[float, float, float]:
        """(alpha13, alpha13', alpha13''): the bearing angles around the wrist ring (Table 5)."""
        return (self.alpha13, self.alpha13 - TWO_PI_3, self.alpha13 + TWO_PI_3)


def inertia_about_com(printed, mass: float, com) -> np.ndarray:
    """The inertia tensor about the COM (kg m^2, body axes) from a Section 4 matrix as printed.

    docs/errata.md item 18: Section 4 prints SolidWorks' moments "taken at the output
    coordinate system", about the body frame's *origin*, with SolidWorks' sign for the
    products of inertia (+integral of x y dm). So, with P the printed matrix, m the mass and
    c the COM (body frame):

        I_origin = P with its off-diagonal signs flipped,
        I_com = I_origin - m (|c|^2 E - c c^T)     (parallel-axis theorem).

    This is the only place the conversion is made; every file and the dynamics use it.
    """
    p = np.array(printed, dtype=float)
    c = np.array(com, dtype=float)
    origin = np.where(np.eye(3, dtype=bool), p, -p)
    # Elementwise sums, not BLAS: the files must not depend on the BLAS build.
    com_inertia = origin - mass * ((c * c).sum() * np.eye(3) - np.outer(c, c))
    return com_inertia + 0.0  # + 0.0: a printed zero product stays 0.0, never -0.0


@dataclass(frozen=True)
class MassProperties:
    """One body's Section 4 values as printed, in the body's frame (Table 7).

    ``mass`` (kg) and ``com`` (m) are what they say. ``inertia`` (kg m^2, rows of a symmetric
    3x3) is the matrix *as printed*: not the tensor about the COM that the text announces,
    but SolidWorks' figures about the frame origin with its product-of-inertia sign
    (docs/errata.md item 18). Use :attr:`com_inertia`, the tensor about the COM.
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]  # as printed; see com_inertia

    @property
    def printed_inertia(self) -> np.ndarray:
        """The Section 4 matrix exactly as printed (3, 3): about the origin, SolidWorks' sign."""
        return np.array(self.inertia, dtype=float)

    @property
    def com_inertia(self) -> np.ndarray:
        """The inertia tensor about the COM in the body axes (3, 3), kg m^2: the printed
        matrix converted by :func:`inertia_about_com` (docs/errata.md item 18)."""
        return inertia_about_com(self.inertia, self.mass, self.com)


def _sym(xx, xy, xz, yy, yz, zz):
    return ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))


_SLIDER = MassProperties(
    0.05994136, (0.0, 0.0, -0.00868910), _sym(0.00000961, 0, 0, 0.00000989, 0, 0.00000890)
)
_RAIL = MassProperties(
    0.14820004,
    (-0.08803880, 0.00000222, 0.00949584),
    _sym(0.00002001, -0.00000005, -0.00012515, 0.00146169, 0, 0.00144578),
)

#: Section 4 of the paper as printed, keyed by Table 7 frame name. Frames 0, 1, 2 and 12 have
#: none (docs/errata.md item 16); the handle's values are in frame 14 (item 15). The inertias
#: are about the frame origins (item 18): ``MassProperties.com_inertia`` is the COM tensor.
MASS_PROPERTIES: dict[str, MassProperties] = {
    "3": MassProperties(
        3.42222721,
        (0.04238470, -0.07466000, -0.00583083),
        _sym(0.03278369, -0.00882058, -0.00039780, 0.02600980, 0.00135900, 0.04034464),
    ),
    "4": MassProperties(
        1.75487178,
        (0.05408420, -0.03777320, 0.00297689),
        _sym(0.01371556, -0.00398585, -0.00095332, 0.02047318, 0.00071175, 0.01731919),
    ),
    "4'": MassProperties(
        5.35239000, (0.0, 0.0, 0.0), _sym(0.00700388, 0, 0, 0.00700388, 0, 0.01317901)
    ),
    "5": MassProperties(
        1.45613142,
        (-0.00401306, -0.00116828, -0.00011279),
        _sym(0.01747099, 0.00006494, 0.00000848, 0.00904374, -0.00000851, 0.00895693),
    ),
    "6": _SLIDER,
    "7": _SLIDER,
    "8": _SLIDER,
    "9": _RAIL,
    "10": _RAIL,
    "11": _RAIL,
    "13": MassProperties(
        0.20360330,
        (0.04604890, -0.05986810, -0.00647995),
        _sym(0.00108391, -0.00064377, -0.00000844, 0.00082063, 0.00002664, 0.00158304),
    ),
    "14": MassProperties(
        0.16125801, (0.0, 0.06844240, 0.0), _sym(0.00103949, 0, 0, 0.00002597, 0, 0.00103949)
    ),
}


@dataclass(frozen=True)
class JointDynamics:
    """Table 2 of the paper: static friction (N m), inertia (kg m^2), viscous (N m s/rad)."""

    static_friction: float
    inertia: float
    viscous: float


#: Table 2, keyed by anatomical joint. Only the elbow and forearm are coordinates of the
#: serial model; the wrist rows act on alpha/beta, which are not serial coordinates.
TABLE2: dict[str, JointDynamics] = {
    "elbow": JointDynamics(0.9491, 0.2713, 0.1215),
    "forearm": JointDynamics(0.139, 0.0257, 0.0167),
    "wrist_flexion": JointDynamics(0.109, 0.002, 0.0283),
    "wrist_deviation": JointDynamics(0.112, 0.0033, 0.0225),
}


#: Smoothing velocity v0 of the static friction, ``tau_s sat(v / v0)`` with ``sat(x) =
#: min(1, max(-1, x))`` (rad/s), this project's choice: Table 2 gives Coulomb values, and a sign
#: function cannot be integrated; the saturated ramp reaches tau_s at |v| = v0 and is the one
#: smoothing every engine can hold exactly (MuJoCo's frictionloss is a viscous ramp clipped at
#: tau_s; docs/dynamics.md, docs/mujoco.md).
FRICTION_SMOOTHING_VELOCITY = 0.01


@dataclass(frozen=True)
class AnatomicalRange:
    """Tables 1 and 4: range of motion (deg, as printed) and peak torque (N m)."""

    rom_deg: float
    torque: float
    minus_extreme_deg: float
    plus_extreme_deg: float


#: Table 1 (ROM, torque) with Table 4 (sign conventions; wrist values carry '?' in print).
ANATOMICAL: dict[str, AnatomicalRange] = {
    "elbow": AnatomicalRange(90.0, 7.35, -90.0, 0.0),
    "forearm": AnatomicalRange(180.0, 2.75, -90.0, 90.0),
    "wrist_flexion": AnatomicalRange(65.0, 1.45, -30.0, 30.0),
    "wrist_deviation": AnatomicalRange(63.0, 1.45, -30.0, 30.0),
}

#: Table 3: closed-loop position bandwidth (Hz).
POSITION_BANDWIDTH_HZ = {
    "elbow": 2.8,
    "forearm": 4.2,
    "wrist_flexion": 13.3,
    "wrist_deviation": 10.6,
}


@dataclass(frozen=True)
class ActuatedLimit:
    """Hardware facts: position limits (SI), velocity limit (SI), force/torque limit."""

    lower: float
    upper: float
    velocity: float
    effort: float


def _deg(x: float) -> float:
    return math.radians(x)


#: The five actuated joints (hardware facts), keyed by coordinate name.
ACTUATED: dict[str, ActuatedLimit] = {
    "elbow_flexion": ActuatedLimit(_deg(-91.5), _deg(3.0), _deg(250.0), 10.0),
    "forearm_pronation": ActuatedLimit(_deg(-99.0), _deg(108.0), _deg(300.0), 10.0),
    "rail1_translation": ActuatedLimit(0.050, 0.133, 0.4, 50.0),
    "rail2_translation": ActuatedLimit(0.050, 0.133, 0.4, 50.0),
    "rail3_translation": ActuatedLimit(0.050, 0.133, 0.4, 50.0),
}


@dataclass(frozen=True)
class SolverConventions:
    """How the *lab's* code solves the RPS mechanism (hardware facts), kept as facts.

    Used where the lab's convention is the point: the neutral rail setting (the neutral pose),
    the one-pose-at-a-time baseline of benchmarks/bench_rps.py (fixed guess, tolerance,
    iteration budget) and the test that Eq. 13 converges from the lab's guess within its
    budget. meii-model's own solvers set their own tolerances, in ``kinematics/rps.py``.
    ``rail_hard_stop`` is the lab simulator's; the model's rail limits are ``ACTUATED``'s.
    """

    guess_theta: float = math.pi / 4
    guess_l: float = 0.1305
    guess_xc: float = 0.0923
    tolerance: float = 1e-12
    max_iterations: int = 10
    neutral_rail: float = 0.12  # l1 = l2 = l3 at the neutral pose
    rail_hard_stop: tuple[float, float] = (0.050, 0.1305)  # the lab's simulator


@dataclass(frozen=True)
class Params:
    """The whole parameter set: one object that everything downstream is built from."""

    kin: KinematicParams = field(default_factory=KinematicParams)
    solver: SolverConventions = field(default_factory=SolverConventions)

    @property
    def mass(self) -> dict[str, MassProperties]:
        return MASS_PROPERTIES


DEFAULT = Params()


@dataclass(frozen=True)
class Motor:
    """One actuator's drive (hardware facts, "MAHI Exo-II control library parameters").

    ``ratio``: motor rad per joint rad for a rotation (dimensionless), m of rail travel per
    rad of motor for a rail; a joint force tau needs the motor torque ``tau * ratio``.
    ``torque_constant``: N m/A. The current is ``tau * ratio / torque_constant``.
    """

    ratio: float
    torque_constant: float


INCH = 0.0254  # m
#: Transmission ratios and torque constants of the five motors (hardware facts).
MOTORS: dict[str, Motor] = {
    "elbow_flexion": Motor(0.42 / 4.5, 0.127),
    "forearm_pronation": Motor(0.0662864, 0.0603),
    "rail1_translation": Motor(0.23 * INCH, 0.175),
    "rail2_translation": Motor(0.23 * INCH, 0.175),
    "rail3_translation": Motor(0.23 * INCH, 0.175),
}

#: Magnitudes below this are round-off (cos(pi/2) = 6e-17; the level wrist's alpha = 2e-18
#: from the RPS solve) and are written and kept as 0 (``writers.fmt``, the wrist body's
#: neutral coordinates).
ZERO_SNAP = 1e-15

#: Gravity in frame 0, m/s^2: standard gravity along -y (frame 0 is y up, as the paper has it
#: and OpenSim uses). Every model file and the dynamics take it from here; a z-up build turns
#: its root, not gravity.
GRAVITY = (0.0, -9.80665, 0.0)
