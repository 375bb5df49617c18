"""The closed-chain equations of motion of the exoskeleton, in five coordinates.

    M(u) u_ddot + C(u, u_dot) u_dot + G(u) = tau + Q_friction(u, u_dot) + Q_stops(u, u_dot)

u = (elbow_flexion q6, forearm_pronation q8, l1 q12, l2 q13, l3 q14), SI. The passive
coordinates (q1-q5, q7, q18) are locked at the model's settings; the dependent ones
(q9-q11, q15-q17) follow the RPS loop: their rates are ``q_dot = T(u) u_dot`` with T the
velocity map of :mod:`meii_model.dynamics.wrist` (rho*), their accelerations
``T u_ddot + T_dot u_dot``.

Every term is Kane's projection of the model's rigid bodies onto u: for each body with mass
(the model's ``Inertial``: mass, COM, inertia about the COM in the body frame), the COM
velocity ``Jc u_dot`` and angular velocity ``Jw u_dot`` come from one pass down the model's
joint tree, with the accelerations at zero u_ddot (``ac0``, ``alpha0``); then

    M = sum m Jc^T Jc + Jw^T I Jw,
    C u_dot = sum m Jc^T ac0 + Jw^T (I alpha0 + w x I w),
    G = -sum m Jc^T g,

I the inertia in the world frame. Q_stops are the hard stops of the .osim
(``physics.HardStop.force``, the same law), zero within the travel; a state outside the
travel is refused unless the dynamics are made with ``beyond_travel=True`` (then the stops
push the joint back, as in a forward run that reaches them). Because the loops are closed
by T, this is the reduced
(constrained) system itself: no constraint forces enter, and tau are the five actuator
forces; :meth:`ClosedChainDynamics.constraint_forces` recovers the loop forces and the
locked joints' loads from the open tree (docs/dynamics.md). Arrays inside are
structure-of-arrays (poses last) for speed; the public methods take and return a leading
N axis.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from meii_model.dynamics.wrist import cross, dot, wrist_rates
from meii_model.errors import InputError
from meii_model.kinematics.rps import FORWARD, INVERSE, Status, solve_rps
from meii_model.kinematics.serial import (
    COORDINATE_INDEX,
    COORDINATE_NAMES,
    FIXED,
    PRISMATIC,
    REVOLUTE,
)
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import GRAVITY
from meii_model.robot.model import ACTUATED, PASSIVE, FrictionSpec, RobotModel

#: The actuated coordinates, the default set u (q6, q8, q12, q13, q14).
ACTUATED_COORDINATES = (
    "elbow_flexion", "forearm_pronation", "rail1_translation", "rail2_translation",
    "rail3_translation",
)  # fmt: skip
#: The anatomical set: elbow, forearm, and the wrist's alpha, beta, xc (Eq. 4).
ANATOMICAL_COORDINATES = ("elbow_flexion", "forearm_pronation", "alpha", "beta", "xc")
COORDINATE_SETS = {"actuated": ACTUATED_COORDINATES, "anatomical": ANATOMICAL_COORDINATES}
#: SI unit of each member of the sets.
UNITS = {"elbow_flexion": "rad", "forearm_pronation": "rad", "rail1_translation": "m",
         "rail2_translation": "m", "rail3_translation": "m", "alpha": "rad", "beta": "rad",
         "xc": "m"}  # fmt: skip
#: Poses per pass: arrays this small stay in the CPU's caches.
CHUNK = 8192
#: Batches at least this large are spread over threads (numpy releases the GIL).
PARALLEL_MIN = 16_384
WRIST_SLICE = slice(8, 17)  # q9-q17
ELBOW, FOREARM = COORDINATE_INDEX["elbow_flexion"], COORDINATE_INDEX["forearm_pronation"]
#: The dependent coordinates q9-q11, q15-q17: no force is applied on them.
DEPENDENT = [8, 9, 10, 14, 15, 16]


@dataclass(frozen=True, eq=False)
class Terms:
    """The terms of the equations of motion at N states, leading N axis.

    ``mass`` M (N, 5, 5); ``bias`` C(u, u_dot) u_dot (N, 5); ``gravity`` G (N, 5), the force
    that holds the robot against gravity; ``friction`` Q_friction (N, 5), the friction's
    generalized force (opposes motion; zeros when friction is off); ``stops`` Q_stops (N, 5),
    the hard stops' (zero within the travel and when the stops are off).
    """

    mass: np.ndarray
    bias: np.ndarray
    gravity: np.ndarray
    friction: np.ndarray
    stops: np.ndarray


@dataclass(frozen=True, eq=False)
class LoopForces:
    """The loads the loops and the locks carry at N states, leading N axis, frame 0, SI.

    ``closure`` (N, 2, 3) N: per ``closure_names`` (the model's closures, rail 2 and rail 3
    tip with their ring points), the force that the ring (``body_2``) exerts on the rail
    tip (``body_1``); the ring takes its opposite. ``passive`` (N, 7): the generalized
    forces that hold the locked coordinates ``passive_names`` (q1-q5, q7, q18; N m or N),
    the sign of an actuator that would hold them. ``open_tree`` (N, 18): the open tree's
    inverse dynamics at the chain's q, q_dot, q_ddot (what InverseDynamicsTool reports);
    ``closure_generalized`` (N, 18) = Phi_q^T lambda, the loops' share of it.
    """

    closure: np.ndarray
    passive: np.ndarray
    open_tree: np.ndarray
    closure_generalized: np.ndarray
    closure_names: tuple[str, ...]
    passive_names: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class ChainState:
    """Positions of N states: u (N, 5), the 18 coordinates q (N, 18), the RPS solution
    qp (N, 12) and its :class:`~meii_model.kinematics.rps.Status` per row."""

    u: np.ndarray
    q: np.ndarray
    qp: np.ndarray
    status: np.ndarray


def _as_rows(x, name: str, width: int = 5) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    arr = arr.reshape(1, width) if arr.ndim == 1 and arr.shape == (width,) else arr
    if arr.ndim != 2 or arr.shape[1] != width:
        raise InputError(f"{name}: shape {np.shape(x)}; expected ({width},) or (N, {width})")
    return arr


class _Joint:
    """A moving joint of the tree (constant parts folded into ``origin``)."""

    def __init__(self, parent, child, kind, origin, axis, index):
        self.parent, self.child, self.kind, self.index = parent, child, kind, index
        self.rot = np.ascontiguousarray(origin[:3, :3])
        self.offset = origin[:3, 3].copy()
        self.axis = np.asarray(axis, float)
        ex = self.axis
        self.skew = np.array([[0, -ex[2], ex[1]], [ex[2], 0, -ex[0]], [-ex[1], ex[0], 0]])
        self.outer = np.outer(ex, ex)


class _Link:
    """World pose and motion of one link, structure-of-arrays (poses last).

    R (3, 3, N), o (3, N); w (3, N) angular velocity; Jw, Jv (3, 5, N) angular and origin
    velocity per unit u_dot; al0, a0 (3, N) angular and origin acceleration at zero u_ddot.
    """

    __slots__ = ("R", "o", "w", "Jw", "Jv", "al0", "a0")

    def __init__(self, R, o, w, Jw, Jv, al0, a0):
        self.R, self.o, self.w, self.Jw, self.Jv, self.al0, self.a0 = R, o, w, Jw, Jv, al0, a0


def _matmul_const(r, m):
    """(3, 3, N) @ (3, 3) constant."""
    return np.einsum("ikn,kj->ijn", r, m)


def _apply(r, v):
    """(3, 3, N) @ (3,) constant or (3, N)."""
    if v.ndim == 1:
        return r[:, 0] * v[0] + r[:, 1] * v[1] + r[:, 2] * v[2]
    return r[:, 0] * v[0] + r[:, 1] * v[1] + r[:, 2] * v[2]


def _shown(value: float, name: str) -> str:
    """A coordinate's value for a message: SI to 6 significant digits, with degrees beside
    radians (``0.2 rad (11.46 deg)``)."""
    if UNITS[name] == "rad":
        return f"{value:.6g} rad ({math.degrees(value):.2f} deg)"
    return f"{value:.6g} m"


class ClosedChainDynamics:
    """The closed-chain dynamics of one :class:`~meii_model.robot.model.RobotModel` (one arm, one
    subject), batch first: every method takes arrays with a leading N axis.

    ``friction``: True (the model's Table 2 rows, ``RobotModel.friction``), False or None
    (off), or a sequence of :class:`~meii_model.robot.model.FrictionSpec` (for example with another
    smoothing velocity v0). ``gravity`` (3,) m/s^2 in frame 0, by default -y (OpenSim's).
    ``stops``: True (the .osim's hard stops, ``physics.hard_stops``), False or None (off), or
    a sequence of :class:`~meii_model.robot.physics.HardStop`. ``beyond_travel``: accept
    states whose actuated coordinates are outside their travel (the model's ranges, the
    hardware limits); by default such a state is refused with an InputError naming the
    coordinate and its range.
    """

    def __init__(self, model: RobotModel, friction=True, gravity=GRAVITY, stops=True,
                 beyond_travel: bool = False) -> None:  # fmt: skip
        from meii_model.robot.physics import hard_stops

        self.model = model
        self.params = model.params
        self.gravity_vector = np.asarray(gravity, dtype=float)
        if stops is True:
            stops = hard_stops(model)
        by_name = {stop.coordinate: stop for stop in (stops or ())}
        unknown = sorted(set(by_name) - set(ACTUATED_COORDINATES))
        if unknown:
            raise InputError(f"stops: {', '.join(unknown)} is not an actuated coordinate "
                             f"({', '.join(ACTUATED_COORDINATES)})")  # fmt: skip
        #: The stop of each actuated coordinate (None: no stop), in u order.
        self.stops = tuple(by_name.get(name) for name in ACTUATED_COORDINATES)
        self.beyond_travel = bool(beyond_travel)
        self.travel = tuple((model.coordinate(n).lower, model.coordinate(n).upper)
                            for n in ACTUATED_COORDINATES)  # fmt: skip
        if friction is True:
            friction = model.friction
        self.friction_specs: tuple[FrictionSpec, ...] = tuple(friction or ())
        known = set(COORDINATE_INDEX) | {"alpha", "beta"}
        for spec in self.friction_specs:
            if spec.variable not in known:
                raise InputError(f"friction {spec.direction}: variable {spec.variable!r} is "
                                 f"neither a coordinate nor alpha/beta")  # fmt: skip
        self.defaults = model.default_q.copy()
        roles = {c.name: c.role for c in model.coordinates}
        self._moving = {c.name for c in model.coordinates if c.role != PASSIVE}
        self._build_tree(roles)
        self._index = [COORDINATE_INDEX[name] for name in ACTUATED_COORDINATES]
        if [c.name for c in model.coordinates if c.role == ACTUATED] != list(
                ACTUATED_COORDINATES):  # fmt: skip
            raise InputError("model: the actuated coordinates must be q6, q8, q12-q14")

    # ----------------------------------------------------------------------------------
    # The tree: static links folded, moving joints kept.

    def _build_tree(self, roles) -> None:
        from meii_model.kinematics.serial import joint_motion

        poses = {"world": np.eye(4)}
        static_parent = {}  # link -> (moving ancestor link or "world", fixed transform)
        self._joints: list[_Joint] = []
        self._static: dict[str, np.ndarray] = {}
        for joint in self.model.joints:
            base, transform = static_parent.get(joint.parent, (joint.parent, np.eye(4)))
            origin = transform @ joint.origin
            moving = joint.kind != FIXED and roles.get(joint.coordinate) != PASSIVE
            if moving:
                index = COORDINATE_INDEX[joint.coordinate]
                self._joints.append(_Joint(base, joint.child, joint.kind, origin, joint.axis,
                                           index))  # fmt: skip
                continue
            value = np.array([self.defaults[COORDINATE_INDEX[joint.coordinate]]]
                             if joint.coordinate else [0.0])  # fmt: skip
            motion = joint_motion(joint.kind, joint.axis, value)[0]
            static_parent[joint.child] = (base, origin @ motion)
        self._static_parent = static_parent
        parent_of = {joint.child: joint.parent for joint in self.model.joints}

        def ancestry(link):
            chain = {link}
            while link in parent_of:
                link = parent_of[link]
                chain.add(link)
            return chain

        self._ancestry = {name: ancestry(name) for name in
                          {b.name for b in self.model.bodies} | set(parent_of)}  # fmt: skip
        del poses
        merged: dict[str, list] = {}
        # Every body with mass, unmerged and with those fixed to the world, for the loads
        # the locks and loops carry (constraint_forces_at).
        self._parts: list[tuple[str, str, float, np.ndarray, np.ndarray]] = []
        for body in self.model.bodies:
            if body.inertial is None or body.inertial.mass == 0.0:
                continue
            base, transform = static_parent.get(body.name, (body.name, np.eye(4)))
            self._parts.append((body.name, base, float(body.inertial.mass),
                                transform[:3, :3] @ body.inertial.com + transform[:3, 3],
                                transform[:3, :3] @ body.inertial.inertia
                                @ transform[:3, :3].T))  # fmt: skip
            if base == "world":
                continue  # fixed to the world: no motion, constant potential energy
            inertial = body.inertial
            com = transform[:3, :3] @ inertial.com + transform[:3, 3]
            inertia = transform[:3, :3] @ inertial.inertia @ transform[:3, :3].T
            merged.setdefault(base, []).append((float(inertial.mass), com, inertia))
        # Bodies that move as one (a link and those locked to it) are one rigid body: total
        # mass, common COM, inertia about it (parallel axis theorem), in the link's frame.
        self._bodies = []
        for base, parts in merged.items():
            mass = sum(m for m, _, _ in parts)
            com = sum(m * c for m, c, _ in parts) / mass
            inertia = sum(i + m * (np.dot(c - com, c - com) * np.eye(3)
                                   - np.outer(c - com, c - com)) for m, c, i in parts)
            self._bodies.append((base, mass, com, inertia))

    # ----------------------------------------------------------------------------------
    # States.

    def state(self, values, coordinates: str = "actuated") -> ChainState:
        """The positions of N states given in the ``coordinates`` set (N, 5). A row whose
        wrist cannot be solved (NaN, out of reach, no working-mode assembly) has NaN
        coordinates, so every term computed from it is NaN; ``status`` says why, and
        :meth:`check_state` raises for the first such row."""
        values = _as_rows(values, "u")
        if coordinates not in COORDINATE_SETS:
            raise InputError(f"coordinates={coordinates!r}: allowed values are "
                             f"{', '.join(COORDINATE_SETS)}")  # fmt: skip
        given = FORWARD if coordinates == "actuated" else INVERSE
        with np.errstate(invalid="ignore"):
            sol = solve_rps(values[:, 2:5], given, params=self.params)
        qp = sol.q
        n = values.shape[0]
        q = np.empty((n, 18))
        q[:] = self.defaults
        q[:, ELBOW], q[:, FOREARM] = values[:, 0], values[:, 1]
        with np.errstate(invalid="ignore"):
            q[:, WRIST_SLICE] = serial_from_rps(qp, self.params)
        u = values.copy() if given == FORWARD else np.column_stack([values[:, :2], qp[:, 3:6]])
        return ChainState(u, q, qp, sol.status)

    def check_travel(self, u) -> None:
        """Raise InputError naming the first actuated coordinate of ``u`` (N, 5) outside its
        travel, with its range (NaN rows pass: their status says why), unless the dynamics
        were made with ``beyond_travel=True``. Every method that computes at given states
        checks them so (:meth:`state` itself only solves them: its status says
        ``RAIL_OUT_OF_TRAVEL``)."""
        if self.beyond_travel:
            return
        u = np.asarray(u, dtype=float)
        for k, (name, (lower, upper)) in enumerate(zip(ACTUATED_COORDINATES, self.travel,
                                                       strict=True)):  # fmt: skip
            with np.errstate(invalid="ignore"):
                outside = np.flatnonzero((u[:, k] < lower) | (u[:, k] > upper))
            if outside.size:
                i = int(outside[0])
                raise InputError(
                    f"row {i + 1}: {name} = {_shown(float(u[i, k]), name)} is outside its "
                    f"travel {_shown(lower, name)} .. {_shown(upper, name)} (the "
                    "dynamics take it with beyond_travel=True: the hard stops then push it "
                    "back)")  # fmt: skip

    def stop_forces(self, u, du) -> np.ndarray:
        """Q_stops (N, 5) at actuated positions ``u`` and rates ``du`` (N, 5, or (5,) for one
        state): each stop's ``HardStop.force`` on its coordinate (zero within the travel)."""
        u = np.asarray(u, dtype=float).reshape(-1, 5)
        du = np.asarray(du, dtype=float).reshape(-1, 5)
        out = np.zeros(np.broadcast_shapes(u.shape, du.shape))
        for k, stop in enumerate(self.stops):
            if stop is not None:
                out[:, k] = stop.force(u[:, k], du[:, k])
        return out

    def check_state(self, state: ChainState, allow=(Status.OK, Status.RAIL_OUT_OF_TRAVEL)):
        """Raise InputError naming the first row whose wrist could not be solved."""
        bad = ~np.isin(state.status, [int(s) for s in allow])
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            reason = Status(int(state.status[i])).reason
            raise InputError(f"row {i + 1}: u = {state.u[i].tolist()}: {reason}")

    # ----------------------------------------------------------------------------------
    # The pass down the tree.

    def _rates(self, state: ChainState, du, sl):
        """T rows, rates and biases of the moving tree coordinates for rows ``sl``."""
        wr = wrist_rates(state.qp[sl], state.q[sl, WRIST_SLICE], du[sl, 2:5], self.params)
        n = wr.serial_rate.shape[1]
        rows, rates, biases = {}, {}, {}
        for col, index in ((0, ELBOW), (1, FOREARM)):
            t = np.zeros((5, 1))
            t[col] = 1.0
            rows[index], rates[index], biases[index] = t, du[sl, col], None
        for k in range(9):
            t = np.zeros((5, n))
            t[2:5] = wr.serial_map[k]
            rows[8 + k], rates[8 + k], biases[8 + k] = t, wr.serial_rate[k], wr.serial_bias[k]
        return rows, rates, biases, wr

    def _walk(self, rows, rates, biases, q):
        """Every moving link's :class:`_Link`, parents first. A link fixed to the world has
        None for its (zero) motion, which spares the work of adding zeros."""
        links = {"world": _Link(np.eye(3)[:, :, None], np.zeros((3, 1)), None, None, None,
                                None, None)}  # fmt: skip
        for jt in self._joints:
            p = links[jt.parent]
            rj = _matmul_const(p.R, jt.rot)
            r = _apply(p.R, jt.offset)
            oj = p.o + r
            moving = p.w is not None
            if moving:
                jv = p.Jv + cross(p.Jw, r[:, None])
                a0 = p.a0 + cross(p.al0, r) + cross(p.w, cross(p.w, r))
            axis = _apply(rj, jt.axis)
            t, qd, qdd = rows[jt.index], rates[jt.index], biases[jt.index]
            value = q[:, jt.index]
            if jt.kind == REVOLUTE:
                c, s = np.cos(value), np.sin(value)
                rc = c * rj + s * _matmul_const(rj, jt.skew) + (1.0 - c) * _matmul_const(
                    rj, jt.outer)  # fmt: skip
                w = axis * qd
                jw = axis[:, None] * t[None]
                al0 = axis * qdd if qdd is not None else None
                if moving:
                    w = w + p.w
                    jw = jw + p.Jw
                    spin = cross(p.w, axis) * qd
                    al0 = p.al0 + spin if al0 is None else al0 + p.al0 + spin
                else:
                    jv, a0 = np.zeros((3, 5, 1)), np.zeros((3, 1))
                al0 = np.zeros((3, 1)) if al0 is None else al0
                links[jt.child] = _Link(rc, oj, w, jw, jv, al0, a0)
            elif jt.kind == PRISMATIC:
                shift = axis * value
                jv_c = axis[:, None] * t[None]
                a0_c = axis * qdd if qdd is not None else np.zeros((3, 1))
                if moving:
                    jv_c = jv_c + jv + cross(p.Jw, shift[:, None])
                    a0_c = (a0_c + a0 + cross(p.al0, shift) + cross(p.w, cross(p.w, shift))
                            + 2.0 * cross(p.w, axis) * qd)  # fmt: skip
                    links[jt.child] = _Link(rj, oj + shift, p.w, p.Jw, jv_c, p.al0, a0_c)
                else:
                    zero = np.zeros((3, 1))
                    links[jt.child] = _Link(rj, oj + shift, zero, np.zeros((3, 5, 1)), jv_c,
                                            zero, a0_c)  # fmt: skip
        return links

    def _terms_chunk(self, state: ChainState, du, sl, want_bias=True):
        rows, rates, biases, wr = self._rates(state, du, sl)
        q = state.q[sl]
        links = self._walk(rows, rates, biases, q)
        n = q.shape[0]
        mass = np.zeros((5, 5, n))
        bias = np.zeros((5, n))
        grav = np.zeros((5, n))
        g = self.gravity_vector
        for base, m, com, inertia in self._bodies:
            lk = links[base]
            rc = _apply(lk.R, com)
            jc = lk.Jv + cross(lk.Jw, rc[:, None])
            # Angular velocity in the body frame: Jw^T (R I R^T) Jw = (R^T Jw)^T I (R^T Jw).
            jw_b = np.einsum("kan,kpn->apn", lk.R, lk.Jw)
            ijw_b = np.einsum("ab,bpn->apn", inertia, jw_b)
            mass += m * np.einsum("apn,aqn->pqn", jc, jc) + np.einsum("apn,aqn->pqn", jw_b, ijw_b)
            grav -= m * (jc[0] * g[0] + jc[1] * g[1] + jc[2] * g[2])
            if want_bias:
                ac0 = lk.a0 + cross(lk.al0, rc) + cross(lk.w, cross(lk.w, rc))
                w_b = np.einsum("kan,kn->an", lk.R, lk.w)
                al_b = np.einsum("kan,kn->an", lk.R, lk.al0)
                torque_b = inertia @ al_b + cross(w_b, inertia @ w_b)
                bias += np.einsum("apn,an->pn", jc, m * ac0) + np.einsum("apn,an->pn", jw_b,
                                                                           torque_b)  # fmt: skip
        friction = self._friction_chunk(rows, du[sl], wr, n)
        return mass, bias, grav, friction

    # ----------------------------------------------------------------------------------
    # The loads the loops and the locks carry.

    def _frame(self, links, link: str, n: int):
        """World rotation (3, 3, N) and origin (3, N) of ``link`` (folded links included)."""
        base, transform = self._static_parent.get(link, (link, np.eye(4)))
        lk = links[base]
        rot = np.broadcast_to(_matmul_const(lk.R, transform[:3, :3]), (3, 3, n))
        origin = np.broadcast_to(lk.o + _apply(lk.R, transform[:3, 3]), (3, n))
        return rot, origin

    def _wrenches(self, links, ddu, n):
        """Per body: name, COM c (3, N), and the force m (a_c - g) and moment about the COM
        I alpha + w x I w (3, N) that its motion and weight take, in frame 0."""
        out = []
        g = self.gravity_vector[:, None]
        for name, base, m, com, inertia in self._parts:
            lk = links[base]
            rot = np.broadcast_to(lk.R, (3, 3, n))
            rc = _apply(rot, com)
            c = np.broadcast_to(lk.o, (3, n)) + rc
            if lk.w is None:  # fixed to the world
                out.append((name, c, np.broadcast_to(-m * g, (3, n)), np.zeros((3, n))))
                continue
            jc = lk.Jv + cross(lk.Jw, rc[:, None])
            ac = (lk.a0 + cross(lk.al0, rc) + cross(lk.w, cross(lk.w, rc))
                  + np.einsum("apn,pn->an", jc, ddu))  # fmt: skip
            alpha = lk.al0 + np.einsum("apn,pn->an", lk.Jw, ddu)
            w_b = np.einsum("kan,kn->an", rot, np.broadcast_to(lk.w, (3, n)))
            al_b = np.einsum("kan,kn->an", rot, np.broadcast_to(alpha, (3, n)))
            moment = _apply(rot, inertia @ al_b + cross(w_b, inertia @ w_b))
            out.append((name, c, m * (ac - g), moment))
        return out

    def constraint_forces_at(self, state: ChainState, du, ddu) -> LoopForces:
        """:class:`LoopForces` at positions ``state``, actuated rates ``du`` and
        accelerations ``ddu`` (N, 5) (docs/dynamics.md, "Constraint (loop) forces").

        The open tree's inverse dynamics (Newton-Euler, every body with mass) at the
        consistent q, q_dot = T u_dot, q_ddot = T u_ddot + T_dot u_dot gives tau_open (18);
        it equals the forces applied on the joints plus Phi_q^T lambda, Phi = p_1 - p_2 the
        two closures' point gaps (frame 0). The six dependent rows (q9-q11, q15-q17) carry
        no applied force, so Phi_D^T lambda = tau_open_D, Phi_D invertible wherever T is.
        """
        n = state.q.shape[0]
        du = np.broadcast_to(_as_rows(du, "du"), (n, 5))
        ddu = np.broadcast_to(_as_rows(ddu, "ddu"), (n, 5))
        rows, rates, biases, _ = self._rates(state, du, slice(None))
        links = self._walk(rows, rates, biases, state.q)
        wrenches = self._wrenches(links, ddu.T, n)
        points = []
        for closure in self.model.closures:
            pair = []
            for body, point in ((closure.body_1, closure.point_1),
                                (closure.body_2, closure.point_2)):  # fmt: skip
                rot, origin = self._frame(links, body, n)
                pair.append((body, origin + _apply(rot, np.asarray(point, float))))
            points.append(pair)
        open_tree = np.zeros((18, n))
        jacobian = np.zeros((18, 3 * len(points), n))  # Phi_q^T
        for joint in self.model.joints:
            if joint.coordinate is None:
                continue
            index = COORDINATE_INDEX[joint.coordinate]
            rot, origin = self._frame(links, joint.child, n)
            axis = _apply(rot, np.asarray(joint.axis, float))
            force, moment = np.zeros((3, n)), np.zeros((3, n))
            for name, c, f, mo in wrenches:
                if joint.child in self._ancestry[name]:
                    force += f
                    moment += mo + cross(c - origin, f)
            open_tree[index] = dot(axis, moment if joint.kind == REVOLUTE else force)
            for k, pair in enumerate(points):
                for sign, (body, x) in zip((1.0, -1.0), pair, strict=True):
                    if joint.child in self._ancestry[body]:
                        col = cross(axis, x - origin) if joint.kind == REVOLUTE else axis
                        jacobian[index, 3 * k:3 * k + 3] += sign * col
        a = jacobian[DEPENDENT].transpose(2, 0, 1)
        lam = np.linalg.solve(a, open_tree[DEPENDENT].T[..., None])[..., 0]  # (N, 3 k)
        carried = np.einsum("ikn,nk->ni", jacobian, lam)
        passive = [COORDINATE_INDEX[c.name] for c in self.model.coordinates
                   if c.role == PASSIVE]  # fmt: skip
        return LoopForces(
            closure=lam.reshape(n, len(points), 3),
            passive=open_tree.T[:, passive] - carried[:, passive],
            open_tree=open_tree.T.copy(),
            closure_generalized=carried,
            closure_names=tuple(c.name for c in self.model.closures),
            passive_names=tuple(COORDINATE_NAMES[i] for i in passive),
        )

    def _friction_chunk(self, rows, du, wr, n):
        out = np.zeros((5, n))
        for spec in self.friction_specs:
            if spec.variable in ("alpha", "beta"):
                row = np.zeros((5, n))
                row[2:5] = wr.anatomical_map[0 if spec.variable == "alpha" else 1]
            else:
                index = COORDINATE_INDEX[spec.variable]
                row = rows.get(index)
                if row is None:
                    continue  # a locked coordinate does not move: no friction
            velocity = (row * du.T).sum(axis=0)
            out += spec.torque(velocity) * row
        return out

    def _map_chunks(self, fn, n):
        bounds = list(range(0, n, CHUNK)) + [n]
        slices = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        if n >= PARALLEL_MIN and len(slices) > 1:
            workers = min(os.cpu_count() or 1, 8)
            with ThreadPoolExecutor(workers) as pool:
                return list(pool.map(fn, slices))
        return [fn(s) for s in slices]

    def terms_at(self, state: ChainState, du, want_bias: bool = True) -> Terms:
        """:class:`Terms` at positions ``state`` and actuated rates ``du`` (N, 5)."""
        n = state.q.shape[0]
        du = np.broadcast_to(_as_rows(du, "du"), (n, 5))
        parts = self._map_chunks(lambda s: self._terms_chunk(state, du, s, want_bias), n)
        mass = np.concatenate([p[0] for p in parts], axis=-1).transpose(2, 0, 1)
        bias = np.concatenate([p[1] for p in parts], axis=-1).T
        grav = np.concatenate([p[2] for p in parts], axis=-1).T
        fric = np.concatenate([p[3] for p in parts], axis=-1).T
        return Terms(mass, bias, grav, fric, self.stop_forces(state.u, du))

    # ----------------------------------------------------------------------------------
    # At given positions (a ChainState), actuated set.

    def inverse_at(self, state: ChainState, du, ddu) -> np.ndarray:
        """tau = M u_ddot + C u_dot + G - Q_friction - Q_stops (N, 5) at positions ``state``."""
        t = self.terms_at(state, du)
        ddu = np.broadcast_to(_as_rows(ddu, "ddu"), t.bias.shape)
        return (np.einsum("nij,nj->ni", t.mass, ddu) + t.bias + t.gravity - t.friction
                - t.stops)  # fmt: skip

    def forward_at(self, state: ChainState, du, tau) -> np.ndarray:
        """u_ddot = M^-1 (tau + Q_friction + Q_stops - C u_dot - G) (N, 5) at positions
        ``state``."""
        t = self.terms_at(state, du)
        tau = np.broadcast_to(_as_rows(tau, "tau"), t.bias.shape)
        rhs = tau + t.friction + t.stops - t.bias - t.gravity
        return np.linalg.solve(t.mass, rhs[..., None])[..., 0]

    # ----------------------------------------------------------------------------------
    # The public methods: either coordinate set.

    def actuated_motion(self, values, du=None, ddu=None, coordinates: str = "actuated"):
        """(state, du, ddu, J, du_bias) in the actuated set for inputs in ``coordinates``:
        J (N, 5, 5) = d(u)/d(coordinates), du_bias = J_dot x_dot (None for actuated)."""
        state = self.state(values, coordinates)
        self.check_travel(state.u)
        n = state.q.shape[0]
        du = np.zeros((n, 5)) if du is None else np.broadcast_to(_as_rows(du, "du"), (n, 5))
        ddu = None if ddu is None else np.broadcast_to(_as_rows(ddu, "ddu"), (n, 5))
        if coordinates == "actuated":
            return state, du, ddu, None, None
        # x = (elbow, forearm, alpha, beta, xc): x_w_dot = K l_dot, x_w_ddot = K l_ddot + k0.
        with np.errstate(invalid="ignore"):
            zero = wrist_rates(state.qp, state.q[:, WRIST_SLICE], np.zeros((n, 3)), self.params)
            k_inv = np.linalg.inv(zero.anatomical_map.transpose(2, 0, 1))
            du_u = np.array(du)
            du_u[:, 2:5] = np.einsum("nij,nj->ni", k_inv, du[:, 2:5])
            rates = wrist_rates(state.qp, state.q[:, WRIST_SLICE], du_u[:, 2:5], self.params)
        bias_w = -np.einsum("nij,nj->ni", k_inv, rates.anatomical_bias.T)
        du_bias = np.zeros((n, 5))
        du_bias[:, 2:5] = bias_w
        jac = np.zeros((n, 5, 5))
        jac[:, 0, 0] = jac[:, 1, 1] = 1.0
        jac[:, 2:5, 2:5] = k_inv
        ddu_u = None
        if ddu is not None:
            ddu_u = np.einsum("nij,nj->ni", jac, ddu) + du_bias
        return state, du_u, ddu_u, jac, du_bias

    def terms(self, u, du=None, coordinates: str = "actuated") -> Terms:
        """:class:`Terms` (M, C u_dot, G, Q_friction) at N states, in ``coordinates``
        ("actuated": u = (q6, q8, l1, l2, l3), "anatomical": (q6, q8, alpha, beta, xc))."""
        state, du_u, _, jac, du_bias = self.actuated_motion(u, du, None, coordinates)
        t = self.terms_at(state, du_u)
        if jac is None:
            return t
        jt = jac.transpose(0, 2, 1)
        return Terms(
            jt @ t.mass @ jac,
            np.einsum("nij,nj->ni", jt, t.bias + np.einsum("nij,nj->ni", t.mass, du_bias)),
            np.einsum("nij,nj->ni", jt, t.gravity),
            np.einsum("nij,nj->ni", jt, t.friction),
            np.einsum("nij,nj->ni", jt, t.stops),
        )

    def mass_matrix(self, u, coordinates: str = "actuated") -> np.ndarray:
        """M(u) (N, 5, 5), symmetric positive definite (kg, kg m, kg m^2)."""
        return self.terms(u, None, coordinates).mass

    def bias(self, u, du, coordinates: str = "actuated") -> np.ndarray:
        """C(u, u_dot) u_dot (N, 5): the Coriolis and centrifugal forces (N m, N)."""
        return self.terms(u, du, coordinates).bias

    def gravity(self, u, coordinates: str = "actuated") -> np.ndarray:
        """G(u) (N, 5): the generalized force of gravity to hold (dV/du)."""
        return self.terms(u, None, coordinates).gravity

    def gravity_compensation(self, u, coordinates: str = "actuated") -> np.ndarray:
        """The actuator forces (N, 5) that hold the robot still at u: G(u)."""
        return self.gravity(u, coordinates)

    def friction(self, u, du, coordinates: str = "actuated") -> np.ndarray:
        """Q_friction(u, u_dot) (N, 5), the friction's generalized force (zeros when off)."""
        return self.terms(u, du, coordinates).friction

    def inverse(self, u, du, ddu, coordinates: str = "actuated") -> np.ndarray:
        """The actuator forces (N, 5) that give accelerations ``ddu`` at (u, du):
        tau = M ddu + C du + G - Q_friction (N m for q6, q8; N for the rails)."""
        state, du_u, ddu_u, jac, _ = self.actuated_motion(u, du, ddu, coordinates)
        tau = self.inverse_at(state, du_u, ddu_u)
        return tau if jac is None else np.einsum("nji,nj->ni", jac, tau)

    def forward(self, u, du, tau, coordinates: str = "actuated") -> np.ndarray:
        """The accelerations (N, 5) that the actuator forces ``tau`` give at (u, du)."""
        state, du_u, _, jac, du_bias = self.actuated_motion(u, du, None, coordinates)
        n = state.q.shape[0]
        tau = np.broadcast_to(_as_rows(tau, "tau"), (n, 5))
        if jac is None:
            return self.forward_at(state, du_u, tau)
        tau_u = np.linalg.solve(jac.transpose(0, 2, 1), tau[..., None])[..., 0]
        ddu = self.forward_at(state, du_u, tau_u)
        return np.linalg.solve(jac, (ddu - du_bias)[..., None])[..., 0]

    def constraint_forces(self, u, du, ddu=None, tau=None,
                          coordinates: str = "actuated") -> LoopForces:  # fmt: skip
        """The loop-closure forces and the locked joints' loads (:class:`LoopForces`) at N
        states, in motion: give the accelerations ``ddu`` or the actuator forces ``tau``
        (then ddu = forward(u, du, tau)), both in ``coordinates``."""
        if (ddu is None) == (tau is None):
            raise InputError("constraint_forces: give exactly one of ddu and tau")
        if ddu is None:
            ddu = self.forward(u, du, tau, coordinates)
        state, du_u, ddu_u, _, _ = self.actuated_motion(u, du, ddu, coordinates)
        return self.constraint_forces_at(state, du_u, ddu_u)

    def effective_inertia(self, u, coordinates: str = "actuated") -> np.ndarray:
        """M's diagonal (N, 5): the inertia felt moving one coordinate with the others
        held (kg m^2 for a rotation, kg for a rail or xc)."""
        return np.diagonal(self.mass_matrix(u, coordinates), axis1=1, axis2=2).copy()

    def kinetic_energy(self, u, du, coordinates: str = "actuated") -> np.ndarray:
        """(N,) J: u_dot^T M u_dot / 2."""
        m = self.mass_matrix(u, coordinates)
        du = np.broadcast_to(_as_rows(du, "du"), (m.shape[0], 5))
        return 0.5 * np.einsum("ni,nij,nj->n", du, m, du)

    def potential_energy(self, u, coordinates: str = "actuated") -> np.ndarray:
        """(N,) J: gravity's potential energy of the moving bodies (up to a constant)."""
        state = self.state(u, coordinates)
        self.check_travel(state.u)
        return self.potential_energy_at(state)

    def motor_currents(self, tau) -> np.ndarray:
        """Motor currents (N, 5) A for actuator forces ``tau`` (N, 5) in the actuated set:
        tau * transmission ratio / torque constant (``params.MOTORS``)."""
        from meii_model.params import MOTORS

        tau = _as_rows(tau, "tau")
        factor = np.array([MOTORS[name].ratio / MOTORS[name].torque_constant
                           for name in ACTUATED_COORDINATES])  # fmt: skip
        return tau * factor

    # ----------------------------------------------------------------------------------
    # Energies and kinematics (for checks and for users).

    def potential_energy_at(self, state: ChainState) -> np.ndarray:
        """Gravitational potential energy (N,) J of the moving bodies, -sum m g . c (the
        bodies fixed to the world are left out: a constant)."""
        n = state.q.shape[0]
        zero = np.zeros((n, 5))
        rows, rates, biases, _ = self._rates(state, zero, slice(None))
        links = self._walk(rows, rates, biases, state.q)
        energy = np.zeros(n)
        for base, m, com, _ in self._bodies:
            lk = links[base]
            c = lk.o + _apply(lk.R, com)
            energy -= m * (c[0] * self.gravity_vector[0] + c[1] * self.gravity_vector[1]
                           + c[2] * self.gravity_vector[2])  # fmt: skip
        return energy

    def link_motion(self, state: ChainState, du):
        """World pose, velocity Jacobians and zero-u_ddot accelerations of every moving link
        (dict of :class:`_Link`, structure-of-arrays), for checks such as the loop closure."""
        rows, rates, biases, _ = self._rates(state, np.broadcast_to(du, (len(state.q), 5)),
                                             slice(None))  # fmt: skip
        return self._walk(rows, rates, biases, state.q)

    def velocity_map_at(self, state: ChainState) -> np.ndarray:
        """T (N, 18, 5): q_dot = T u_dot for all 18 coordinates (passive rows zero)."""
        n = state.q.shape[0]
        rows, _, _, _ = self._rates(state, np.zeros((n, 5)), slice(None))
        out = np.zeros((5, n, 18))
        for index, row in rows.items():
            out[:, :, index] = np.broadcast_to(row, (5, n))
        return out.transpose(1, 2, 0)

    def accelerations_at(self, state: ChainState, du, ddu) -> np.ndarray:
        """q_ddot (N, 18) = T u_ddot + T_dot u_dot of all 18 coordinates (passive zero)."""
        n = state.q.shape[0]
        du = np.broadcast_to(_as_rows(du, "du"), (n, 5))
        ddu = np.broadcast_to(_as_rows(ddu, "ddu"), (n, 5))
        rows, _, biases, _ = self._rates(state, du, slice(None))
        out = np.zeros((n, 18))
        for index, row in rows.items():
            out[:, index] = (np.broadcast_to(row, (5, n)) * ddu.T).sum(axis=0)
            if biases[index] is not None:
                out[:, index] += biases[index]
        return out

    def wrist_map_at(self, state: ChainState) -> np.ndarray:
        """K (N, 3, 3) = d(alpha, beta, xc)/d(l1, l2, l3): the anatomical rows of rho*."""
        n = state.q.shape[0]
        rates = wrist_rates(state.qp, state.q[:, WRIST_SLICE], np.zeros((n, 3)), self.params)
        return rates.anatomical_map.transpose(2, 0, 1).copy()

    def anatomical_rates_at(self, state: ChainState, du, ddu=None):
        """The anatomical set's rates (N, 5) and, given ``ddu``, accelerations (N, 5) of a
        motion given in the actuated set: x_w_dot = K l_dot, x_w_ddot = K l_ddot + K_dot l_dot."""
        n = state.q.shape[0]
        du = np.broadcast_to(_as_rows(du, "du"), (n, 5))
        rates = wrist_rates(state.qp, state.q[:, WRIST_SLICE], du[:, 2:5], self.params)
        k = rates.anatomical_map.transpose(2, 0, 1)
        dx = np.column_stack([du[:, :2], np.einsum("nij,nj->ni", k, du[:, 2:5])])
        if ddu is None:
            return dx
        ddu = np.broadcast_to(_as_rows(ddu, "ddu"), (n, 5))
        ddx = np.column_stack([ddu[:, :2], np.einsum("nij,nj->ni", k, ddu[:, 2:5])
                               + rates.anatomical_bias.T])  # fmt: skip
        return dx, ddx

    def static_link(self, name: str):
        """(moving ancestor, fixed 4x4 transform from it) of a link that moves rigidly with
        another (or itself, identity)."""
        return self._static_parent.get(name, (name, np.eye(4)))


__all__ = [
    "ACTUATED_COORDINATES", "ANATOMICAL_COORDINATES", "COORDINATE_SETS", "ChainState",
    "ClosedChainDynamics", "LoopForces", "Terms", "UNITS",
]  # fmt: skip
