"""The 3-RPS wrist mechanism (Section 2.2 of the paper, with errata 1-7).

The 12 variables of Eq. 4 are ``q' = [theta1, theta2, theta3, l1, l2, l3, alpha, beta,
gamma, xc, yc, zc]`` (rad and m). The 9 constraints (Eq. 1, errata 1-3) are

    phi_i = 5r_i + 5l_i - 5R13 13b_i - 5O13 = 0,    5R13 = R_Y(alpha) R_Z(beta) R_X(gamma).

Three solvers, all vectorized over N poses:

- :func:`solve_inverse` (given alpha, beta, xc): closed form, no iteration (the derivation
  of gamma is in its docstring).
- :func:`solve_forward` (given l1, l2, l3): Newton-Raphson on the three slider angles with the
  three side lengths of the bearing triangle (|B_i - B_j|^2 = 3 r^2) as equations.
- :func:`solve_newton`: Eq. 13 itself, the full 12x12 Newton-Raphson, for any choice of
  three independent variables.

Every solution is checked against the full constraint vector phi (its ``residual``), the rail
travel and the working assembly mode, and carries a per-pose :class:`Status`.
"""

from __future__ import annotations

import enum
import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from meii_model.errors import InputError, SolverError
from meii_model.kinematics import rps_fast
from meii_model.kinematics.rotations import rot_x, rot_y, rot_z
from meii_model.kinematics.serial import ring_attachment_points
from meii_model.params import ACTUATED, DEFAULT, Params

#: Eq. 4, the order of q'.
VARIABLES: tuple[str, ...] = (
    "theta1", "theta2", "theta3", "l1", "l2", "l3", "alpha", "beta", "gamma", "xc", "yc", "zc",
)  # fmt: skip
VARIABLE_INDEX = {name: i for i, name in enumerate(VARIABLES)}
#: SI unit of each variable of Eq. 4: the rails and the ring centre are lengths.
VARIABLE_UNITS: dict[str, str] = {
    name: "m" if name[0] == "l" or name in ("xc", "yc", "zc") else "rad" for name in VARIABLES
}
INVERSE = ("alpha", "beta", "xc")  # set the wrist (errata 5: indices 6, 7, 9)
FORWARD = ("l1", "l2", "l3")  # the rails, what the encoders measure (indices 3, 4, 5)

#: A solution closer than this (in q', m or rad) to the working-mode solution is that mode.
MODE_TOLERANCE = 1e-6
RESIDUAL_TOLERANCE = 1e-10


#: A rail this far beyond its travel (m) is still within it: round-off of a solution whose
#: rail sits on the limit. Every check of the travel takes it (the engines' too).
TRAVEL_TOLERANCE = 1e-12


class Status(enum.IntEnum):
    """Per-pose outcome of a solve. Anything but OK means ``q`` is not to be used."""

    OK = 0
    INVALID_INPUT = 1  # NaN or infinite input
    UNREACHABLE = 2  # no assembly exists for the given values
    RAIL_OUT_OF_TRAVEL = 3  # a rail length outside the hardware travel
    NO_CONVERGENCE = 4  # Newton-Raphson did not reach the tolerance
    SINGULAR = 5  # the Jacobian is (numerically) singular
    OTHER_MODE = 6  # a valid assembly, but not the working mode (continuous with neutral)

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    Status.OK: "ok",
    Status.INVALID_INPUT: "input is NaN or infinite",
    Status.UNREACHABLE: "the wrist cannot reach this pose (no assembly exists)",
    Status.RAIL_OUT_OF_TRAVEL: "a rail length is outside its travel",
    Status.NO_CONVERGENCE: "Newton-Raphson did not converge",
    Status.SINGULAR: "singular configuration (Jacobian not invertible)",
    Status.OTHER_MODE: (
        "the nearest solution is another assembly mode, not the working mode (the one "
        "continuous with the neutral pose without crossing a singularity)"
    ),
}


@dataclass(frozen=True, eq=False)
class RPSSolution:
    """Result of :func:`solve_rps`: ``q`` (N, 12) in the order of Eq. 4, and per pose the
    Newton ``iterations``, the ``residual`` max|phi(q')| (m) and the :class:`Status`."""

    q: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    status: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.status == Status.OK

    @property
    def statuses(self) -> tuple[Status, ...]:
        """The per-pose outcome as :class:`Status` members (``status`` holds their codes as
        an int8 array, for speed over large batches)."""
        return tuple(Status(int(code)) for code in self.status)

    def __len__(self) -> int:
        return self.q.shape[0]

    def column(self, name: str) -> np.ndarray:
        return self.q[:, VARIABLE_INDEX[name]]


# --------------------------------------------------------------------------------------
# Geometry of the mechanism (Eq. 1 with errata 1-3), precomputed once per parameter set.


@dataclass(frozen=True, eq=False)
class Geometry:
    """Constant vectors of Eq. 1 for one parameter set."""

    R: float
    r: float
    a56: float
    slider_rot: np.ndarray  # (3, 3, 3): R_X(alpha5_i)
    r_points: np.ndarray  # (3, 3): 5r_i = R_X(alpha5_i) [0, R, a56]
    b_points: np.ndarray  # (3, 3): 13b_i
    normals: np.ndarray  # (3, 3): n_i = R_X(alpha5_i) e_z, the slider plane normals
    rail_limits: tuple[float, float]

    @classmethod
    def from_params(cls, params: Params = DEFAULT) -> Geometry:
        kin = params.kin
        a5 = np.asarray(kin.alpha5_i)
        rot = rot_x(a5)
        rail = ACTUATED["rail1_translation"]
        return cls(
            R=kin.R,
            r=kin.r,
            a56=kin.a56,
            slider_rot=rot,
            r_points=rot @ np.array([0.0, kin.R, kin.a56]),
            b_points=ring_attachment_points(kin),
            normals=rot[:, :, 2],
            rail_limits=(rail.lower, rail.upper),
        )


# The tables below depend only on the (frozen, hashable) parameter set: cached by its value.


@functools.lru_cache(maxsize=16)
def geometry(params: Params = DEFAULT) -> Geometry:
    return Geometry.from_params(params)


@functools.lru_cache(maxsize=16)
def kernel(params: Params = DEFAULT) -> rps_fast.Kernel:
    return rps_fast.Kernel(geometry(params))


def ring_rotation(alpha, beta, gamma) -> np.ndarray:
    """5R13 = R_Y(alpha) R_Z(beta) R_X(gamma) (Eq. 3), shape (N, 3, 3)."""
    return rot_y(alpha) @ rot_z(beta) @ rot_x(gamma)


def rail_vectors(theta, length, geo: Geometry) -> np.ndarray:
    """5l_i (N, 3, 3), the vector from R_i to B_i (errata 2), for theta, l of shape (N, 3)."""
    local = np.stack([length * np.sin(theta), -length * np.cos(theta), np.zeros_like(theta)], -1)
    return np.einsum("ijk,nik->nij", geo.slider_rot, local)


def constraints(qp, params: Params = DEFAULT) -> np.ndarray:
    """phi(q') of Eq. 5: (N, 9), [phi_1; phi_2; phi_3] with errata 1-3 applied."""
    qp = np.atleast_2d(np.asarray(qp, dtype=float))
    geo = geometry(params)
    theta, length = qp[:, 0:3], qp[:, 3:6]
    rot = ring_rotation(qp[:, 6], qp[:, 7], qp[:, 8])
    centre = qp[:, 9:12]
    ring = np.einsum("nij,kj->nki", rot, geo.b_points)  # 5R13 13b_i
    phi = geo.r_points[None] + rail_vectors(theta, length, geo) - ring - centre[:, None, :]
    return phi.reshape(-1, 9)


def constraint_jacobian(qp, params: Params = DEFAULT) -> np.ndarray:
    """d phi / d q' (N, 9, 12), analytic."""
    qp = np.atleast_2d(np.asarray(qp, dtype=float))
    geo = geometry(params)
    n = qp.shape[0]
    theta, length = qp[:, 0:3], qp[:, 3:6]
    alpha, beta, gamma = qp[:, 6], qp[:, 7], qp[:, 8]
    jac = np.zeros((n, 3, 3, 12))
    st, ct = np.sin(theta), np.cos(theta)
    zero = np.zeros_like(theta)
    d_theta = np.stack([length * ct, length * st, zero], -1)  # local, (N, 3, 3)
    d_len = np.stack([st, -ct, zero], -1)
    d_theta = np.einsum("ijk,nik->nij", geo.slider_rot, d_theta)
    d_len = np.einsum("ijk,nik->nij", geo.slider_rot, d_len)
    for i in range(3):
        jac[:, i, :, i] = d_theta[:, i]
        jac[:, i, :, 3 + i] = d_len[:, i]
    ry, rz, rx = rot_y(alpha), rot_z(beta), rot_x(gamma)
    d_ry = _drot(rot_y, alpha, 1)
    d_rz = _drot(rot_z, beta, 2)
    d_rx = _drot(rot_x, gamma, 0)
    for col, rot in ((6, d_ry @ rz @ rx), (7, ry @ d_rz @ rx), (8, ry @ rz @ d_rx)):
        jac[:, :, :, col] = -np.einsum("nij,kj->nki", rot, geo.b_points)
    for axis in range(3):
        jac[:, :, axis, 9 + axis] = -1.0
    return jac.reshape(n, 9, 12)


def _drot(rot, angle, axis: int):
    """d/da of an elementary rotation about ``axis``: R(a + pi/2) - e e^T."""
    out = rot(angle + np.pi / 2)
    out[:, axis, axis] -= 1.0
    return out


def selection_indices(given) -> tuple[int, int, int]:
    """The indexing function alpha(.) of Eq. 6 as indices into q'."""
    if isinstance(given, str):
        given = (given,)
    names = tuple(given)
    unknown = [g for g in names if g not in VARIABLE_INDEX]
    if len(names) != 3 or unknown or len(set(names)) != 3:
        raise InputError(
            f"given={names!r}: choose three distinct variables among {', '.join(VARIABLES)}"
        )
    return tuple(VARIABLE_INDEX[g] for g in names)


def psi_jacobian(qp, given=INVERSE, params: Params = DEFAULT) -> np.ndarray:
    """psi_q' (N, 12, 12) of Eq. 8: the constraint Jacobian stacked on the selection rows."""
    idx = selection_indices(given)
    jac_phi = constraint_jacobian(qp, params)
    n = jac_phi.shape[0]
    sel = np.zeros((n, 3, 12))
    for row, col in enumerate(idx):
        sel[:, row, col] = 1.0
    return np.concatenate([jac_phi, sel], axis=1)


def velocity_map(qp, given=INVERSE, params: Params = DEFAULT) -> np.ndarray:
    """rho*(q') (N, 12, 3) of Eq. 12/16: q'_dot = rho* q*_dot (12x3, errata 6)."""
    psi = psi_jacobian(qp, given, params)
    rhs = np.zeros((psi.shape[0], 12, 3))
    rhs[:, 9:, :] = np.eye(3)
    return np.linalg.solve(psi, rhs)


def statics(qp, tau_bar, given=INVERSE, params: Params = DEFAULT) -> np.ndarray:
    """tau* = rho(q')^T tau_bar (Section 3.1): (N, 3).

    ``tau_bar`` (N, 9) or (9,) are the generalized forces on the dependent variables (q'
    without ``given``, in Eq. 4 order); rho (9x3) is rho* without the independent rows. The
    result does the same virtual work: tau* . dq* = tau_bar . dq_bar for every admissible
    displacement (docs/kinematics.md on the sign of Eq. 18).
    """
    rho_star = velocity_map(qp, given, params)
    dep = [i for i in range(12) if i not in selection_indices(given)]
    tau_bar = np.broadcast_to(np.asarray(tau_bar, dtype=float), (rho_star.shape[0], 9))
    return np.einsum("nij,ni->nj", rho_star[:, dep, :], tau_bar)


# --------------------------------------------------------------------------------------
# Inverse kinematics: closed form.


def solve_inverse(alpha, beta, xc, params: Params = DEFAULT) -> np.ndarray:
    """q' (N, 12) for wrist angles alpha, beta (rad) and ring position xc (m), closed form.

    For fixed alpha, beta the ring's orientation is known up to gamma, and each bearing B_i
    must lie in its slider's plane, n_i . B_i = a56. The n_i are equally spaced, so the sum
    of the three plane equations loses yc, zc: P cos(gamma) + Q sin(gamma) = 3 a56. The
    working mode is the root nearest 0 (the other, about pi away, is the ring flipped over);
    then yc, zc follow linearly and each rail from its bearing. Unreachable poses give NaN.
    """
    alpha, beta, xc = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (alpha, beta, xc))
    return rps_fast.inverse(kernel(params), *np.broadcast_arrays(alpha, beta, xc))


# --------------------------------------------------------------------------------------
# Forward kinematics: Newton on the three slider angles.


def _neutral_theta(length_mean: np.ndarray, params: Params) -> np.ndarray:
    """Slider angles of the level wrist whose rails equal ``length_mean`` (a start guess)."""
    table = _neutral_table(params)
    return np.stack([np.interp(length_mean, table[:, 3], table[:, i]) for i in range(3)], -1)


@functools.lru_cache(maxsize=16)
def _neutral_table(params: Params) -> np.ndarray:
    """Level-wrist solutions over xc in [0, 0.2] m (rails rise with xc): start guesses."""
    xc = np.linspace(0.0, 0.2, 2001)
    zero = np.zeros_like(xc)
    table = solve_inverse(zero, zero, xc, params)
    table.flags.writeable = False
    return table


def angles_from_ring_rotation(rot: np.ndarray) -> np.ndarray:
    """(alpha, beta, gamma) of 5R13 = R_Y(alpha) R_Z(beta) R_X(gamma), shape (N, 3)."""
    beta = np.arctan2(rot[:, 1, 0], np.hypot(rot[:, 0, 0], rot[:, 2, 0]))
    alpha = np.arctan2(-rot[:, 2, 0], rot[:, 0, 0])
    gamma = np.arctan2(-rot[:, 1, 2], rot[:, 1, 1])
    return np.stack([alpha, beta, gamma], axis=-1)


def solve_forward(
    lengths, params: Params = DEFAULT, guess=None, tol: float = 1e-13, max_iter: int = 30
):
    """q' (N, 12), iterations, converged, singular for rail lengths (N, 3) in m.

    Newton-Raphson on theta_1..3 with the bearing triangle's squared sides as equations
    (:func:`meii_model.kinematics.rps_fast.forward`). The start is ``guess`` (N, 12) if
    given, else the level wrist whose rails equal the mean rail length.
    """
    lengths = np.atleast_2d(np.asarray(lengths, dtype=float))
    if guess is None:
        theta0 = _neutral_theta(lengths.mean(axis=1), params)
    else:
        theta0 = np.broadcast_to(np.atleast_2d(guess), (lengths.shape[0], 12))[:, 0:3]
    return rps_fast.forward(kernel(params), lengths, theta0, tol, max_iter)


# --------------------------------------------------------------------------------------
# Eq. 13: the general Newton-Raphson.


def solve_newton(
    values, given, params: Params = DEFAULT, guess=None, tol: float = 1e-12, max_iter: int = 30
):
    """Eq. 13 for any three independent variables ``given`` (names of Eq. 4).

    Returns q' (N, 12), iterations, converged, singular. The default start is the neutral
    pose (rails 0.12 m, wrist level) with the given values substituted.
    """
    idx = list(selection_indices(given))
    values = np.atleast_2d(np.asarray(values, dtype=float))
    n = values.shape[0]
    if guess is None:
        qp = np.repeat(neutral_pose(params)[None], n, axis=0)
    else:
        qp = np.array(np.broadcast_to(np.atleast_2d(guess), (n, 12)), dtype=float)
    qp[:, idx] = values
    iterations = np.zeros(n, dtype=int)
    singular = np.zeros(n, dtype=bool)
    active = np.nonzero(np.all(np.isfinite(values), axis=1))[0]
    for _ in range(max_iter):
        if active.size == 0:
            break
        sub = qp[active]
        psi = np.concatenate([constraints(sub, params), sub[:, idx] - values[active]], axis=1)
        done = np.max(np.abs(psi), axis=1) < tol
        jac = psi_jacobian(sub, given, params)
        cond_bad = ~done & (np.linalg.cond(jac) > 1e12)
        singular[active[cond_bad]] = True
        go = ~done & ~cond_bad
        if np.any(go):
            step = np.linalg.solve(jac[go], psi[go][..., None])[..., 0]
            qp[active[go]] -= step
            iterations[active[go]] += 1
        active = active[go]
    converged = np.all(np.isfinite(values), axis=1) & ~singular
    converged[active] = False
    # A solution where psi_q' is singular is no solution of Eq. 10: rho* is undefined there.
    ok = np.nonzero(converged)[0]
    if ok.size:
        bad = np.linalg.cond(psi_jacobian(qp[ok], given, params)) > 1e12
        singular[ok[bad]] = True
        converged[ok[bad]] = False
    return qp, iterations, converged, singular


def neutral_pose(params: Params = DEFAULT) -> np.ndarray:
    """q' of the neutral pose: all rails at the lab's neutral 0.12 m, wrist level (12,)."""
    lengths = np.full((1, 3), params.solver.neutral_rail)
    qp, *_ = solve_forward(lengths, params)
    return qp[0]


# --------------------------------------------------------------------------------------
# The public entry point.


def solve_rps(
    values, given=INVERSE, guess=None, params: Params = DEFAULT,
    workers: int | None = None, progress: Callable[[int, int], None] | None = None,
) -> RPSSolution:  # fmt: skip
    """Solve the RPS mechanism for three independent variables (SI units).

    ``values`` (3,) or (N, 3) holds the ``given`` variables in that order (default alpha,
    beta, xc: inverse kinematics; ``("l1", "l2", "l3")``: forward kinematics). ``guess``
    (12,) or (N, 12) is an optional start for the iterative solvers (a warm start).

    A batch is solved in chunks of :data:`CHUNK_POSES` (they stay in the CPU's caches), on
    ``workers`` threads (None: the machine's cores for batches of at least
    :data:`PARALLEL_MIN_POSES`, else one); a forward solve without a guess follows the
    trajectory across the chunks (warm start). ``progress(done, total)`` is called as the
    chunks finish, in order, the last time with ``done == total``.

    A single pose (shape (3,)) that cannot be solved raises :class:`SolverError`; a batch
    returns a per-pose ``status`` instead, with NaN rows where nothing could be solved.
    """
    idx = selection_indices(given)
    arr = np.asarray(values, dtype=float)
    single = arr.ndim == 1
    arr = np.atleast_2d(arr)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"values: shape {np.shape(values)}; expected (3,) or (N, 3)")
    names = tuple(VARIABLES[i] for i in idx)
    if workers is not None and int(workers) < 1:
        raise InputError(f"workers = {workers}: at least 1")
    result = _solve_in_chunks(arr, names, guess, params, workers, progress)
    if single and result.status[0] != Status.OK:
        raise SolverError(
            _describe_failure(names, arr[0], Status(int(result.status[0])), result.q[0], params)
        )
    return result


#: Poses per kernel call: arrays this small stay in the CPU's caches, which makes each numpy
#: pass about twice as fast as over one large batch (measured: benchmarks/bench_rps.py).
CHUNK_POSES = 16_384
#: Batches at least this large are spread over the machine's cores: numpy's ufuncs release
#: the GIL, so threads run the chunks in parallel.
PARALLEL_MIN_POSES = 20_000


def _solve_in_chunks(arr: np.ndarray, names, guess, params: Params, workers, progress):
    n = arr.shape[0]
    if n <= CHUNK_POSES:
        result = _solve_batch(arr, names, guess, params)
        if progress is not None:
            progress(n, n)
        return result
    from concurrent.futures import ThreadPoolExecutor

    starts = range(0, n, CHUNK_POSES)
    chunks = [arr[i : i + CHUNK_POSES] for i in starts]
    if guess is None:
        guesses = [None] * len(chunks)
    else:
        full = np.broadcast_to(np.atleast_2d(np.asarray(guess, dtype=float)), (n, 12))
        guesses = [full[i : i + CHUNK_POSES] for i in starts]
    if workers is None:
        workers = min(os.cpu_count() or 1, 8) if n >= PARALLEL_MIN_POSES else 1
    parts = []
    with ThreadPoolExecutor(int(workers)) as pool:
        solved = pool.map(lambda c, g: _solve_batch(c, names, g, params), chunks, guesses)
        for start, part in zip(starts[1:], solved, strict=False):  # all but the last chunk
            parts.append(part)
            if progress is not None:
                progress(start, n)
        parts.append(next(solved))
    if guess is None and set(names) != set(INVERSE):
        parts = _rejoin_trajectory(chunks, parts, names, params)
    if progress is not None:
        progress(n, n)
    return RPSSolution(
        np.concatenate([p.q for p in parts]),
        np.concatenate([p.iterations for p in parts]),
        np.concatenate([p.residual for p in parts]),
        np.concatenate([p.status for p in parts]),
    )


def _rejoin_trajectory(chunks, parts, names, params):
    """A chunk that starts on a failed pose is re-solved warm from the previous chunk's end,
    so that splitting a trajectory never breaks its warm-start continuation."""
    for j in range(1, len(parts)):
        if parts[j].status[0] != Status.OK and parts[j - 1].status[-1] == Status.OK:
            parts[j] = _solve_batch(chunks[j], names, None, params, start=parts[j - 1].q[-1])
    return parts


def _rows_finite(x: np.ndarray) -> np.ndarray:
    """True for rows without NaN or infinity (a matrix-vector product: NaN and inf
    propagate, and it is far faster than a reduction over a short last axis)."""
    return np.isfinite(x @ np.ones(x.shape[1]))


def _solve_batch(arr, names, guess, params: Params, start=None) -> RPSSolution:
    """Solve every row of ``arr`` and classify it (see :class:`Status`)."""
    n = arr.shape[0]
    finite = _rows_finite(arr)
    status = np.zeros(n, dtype=np.int8)  # Status.OK
    iterations = np.zeros(n, dtype=np.int64)
    if set(names) == set(INVERSE):  # closed form: the working branch by construction
        cols = [np.ascontiguousarray(arr[:, names.index(v)]) for v in INVERSE]
        qp, residual, det = rps_fast.inverse(kernel(params), *cols, checked=True)
        status[finite & ~_rows_finite(qp)] = Status.UNREACHABLE
    else:
        if set(names) == set(FORWARD):
            lengths = arr[:, [names.index(v) for v in FORWARD]]
            qp, iterations, converged, singular = solve_forward(lengths, params, guess)
        else:
            qp, iterations, converged, singular = solve_newton(arr, names, params, guess)
        status[finite & ~converged] = Status.NO_CONVERGENCE
        status[singular] = Status.SINGULAR
        status[_other_mode(qp, params) & (status == Status.OK)] = Status.OTHER_MODE
        if guess is None and set(names) == set(FORWARD):
            _continue_from_level_wrist(lengths, qp, iterations, status, finite, params)
        if guess is None and np.any(status[finite] != Status.OK):
            _continue_along_trajectory(arr, names, qp, iterations, status, params, start)
        residual, det = rps_fast.check(kernel(params), qp)
    with np.errstate(invalid="ignore"):
        beyond = np.sign(det) != _neutral_det_sign(params)
    status[beyond & (status == Status.OK)] = Status.OTHER_MODE
    status[~finite] = Status.INVALID_INPUT
    with np.errstate(invalid="ignore"):
        status[(status == Status.OK) & ~(residual < RESIDUAL_TOLERANCE)] = Status.NO_CONVERGENCE
    lo, hi = geometry(params).rail_limits
    rails = qp[:, 3:6]
    with np.errstate(invalid="ignore"):
        outside = ((rails.min(axis=1) < lo - TRAVEL_TOLERANCE)
                   | (rails.max(axis=1) > hi + TRAVEL_TOLERANCE))  # fmt: skip
    # A rail outside its travel is the concrete reason, also for a pose in another mode.
    status[((status == Status.OK) | (status == Status.OTHER_MODE)) & outside] = (
        Status.RAIL_OUT_OF_TRAVEL
    )
    if set(names) & set(FORWARD):  # a given rail outside travel is the input's fault
        status[finite & outside & (status != Status.INVALID_INPUT)] = Status.RAIL_OUT_OF_TRAVEL
    unusable = (status != Status.OK) & (status != Status.OTHER_MODE)
    unusable &= status != Status.RAIL_OUT_OF_TRAVEL
    if np.any(unusable):
        qp = np.array(qp)
        qp[unusable] = np.nan
    return RPSSolution(qp, iterations, residual, status)




def _other_mode(qp: np.ndarray, params: Params) -> np.ndarray:
    """True where a solution is not the working mode. The working mode is (1) the
    closed-form branch at the solution's own (alpha, beta, xc): gamma nearest 0, ring in
    front of the forearm ring; and (2) on the neutral pose's side of the forward-singularity
    surface, where the forward solver's Jacobian keeps the neutral pose's sign."""
    return _other_branch(qp, params) | _beyond_singularity(qp, params)


def _other_branch(qp: np.ndarray, params: Params) -> np.ndarray:
    ref = solve_inverse(qp[:, 6], qp[:, 7], qp[:, 9], params)
    with np.errstate(invalid="ignore"):
        return ~(np.abs(ref - qp).max(axis=1) < MODE_TOLERANCE)


def _beyond_singularity(qp: np.ndarray, params: Params) -> np.ndarray:
    det = rps_fast.side_jacobian_det(kernel(params), qp)
    with np.errstate(invalid="ignore"):
        return np.sign(det) != _neutral_det_sign(params)


@functools.lru_cache(maxsize=16)
def _neutral_det_sign(params: Params) -> float:
    """Sign of the forward solver's Jacobian at the neutral pose: the working side."""
    det = rps_fast.side_jacobian_det(kernel(params), neutral_pose(params)[None])
    return float(np.sign(det[0]))


#: Steps of the rail-space continuation from the level wrist (forward kinematics).
CONTINUATION_STEPS = 8


def _continue_from_level_wrist(lengths, qp, iterations, status, finite, params) -> None:
    """Re-solve failed forward poses by continuation from the level wrist with the same mean
    rail: the rails move in straight steps from (l, l, l) to the target, each Newton solve
    warm-started from the step before. The working mode is the one continuous with the
    neutral pose; this follows it (vectorized over the failed poses)."""
    failed = np.nonzero(finite & (status != Status.OK))[0]
    if failed.size == 0:
        return
    target = lengths[failed]
    level = np.repeat(target.mean(axis=1, keepdims=True), 3, axis=1)
    guess = np.zeros((failed.size, 12))
    guess[:, 0:3] = _neutral_theta(level[:, 0], params)
    total = np.zeros(failed.size, dtype=np.int64)
    for step in np.linspace(1.0 / CONTINUATION_STEPS, 1.0, CONTINUATION_STEPS):
        guess, its, converged, _ = solve_forward(level + step * (target - level), params, guess)
        total += its
    good = converged & ~_other_mode(guess, params)
    qp[failed[good]] = guess[good]
    iterations[failed[good]] += total[good]
    status[failed[good]] = Status.OK


def _continue_along_trajectory(arr, names, qp, iterations, status, params, start=None):
    """Re-solve each failed pose from the solution of the pose before it (a warm start
    along the trajectory), in order, so a run of hard poses is followed continuously.
    ``start`` is the solution just before the first row (when a batch was split)."""
    for i in np.nonzero((status != Status.OK) & _rows_finite(arr))[0]:
        if i == 0 and start is not None:
            previous = np.asarray(start)[None]
        elif i == 0 or status[i - 1] != Status.OK:
            continue
        else:
            previous = qp[i - 1 : i]
        row = arr[i : i + 1]
        if set(names) == set(FORWARD):
            lengths = row[:, [names.index(v) for v in FORWARD]]
            q1, it1, conv1, _ = solve_forward(lengths, params, previous)
        else:
            q1, it1, conv1, _ = solve_newton(row, names, params, previous)
        if conv1[0] and not _other_mode(q1, params)[0]:
            qp[i], iterations[i], status[i] = q1[0], iterations[i] + it1[0], Status.OK


def _describe_failure(names, values, status: Status, qp, params: Params = DEFAULT) -> str:
    given = ", ".join(f"{k}={_fmt(k, v)}" for k, v in zip(names, values, strict=True))
    extra = f" ({rail_limits_text(qp, params)})" if status == Status.RAIL_OUT_OF_TRAVEL else ""
    return f"cannot solve the wrist for {given}: {status.reason}{extra}"


def rail_limits_text(qp, params: Params = DEFAULT) -> str:
    """'l1=0.1312 m, l2=..., l3=...; allowed 0.050 .. 0.133 m' for a solution q' (12,)."""
    lo, hi = geometry(params).rail_limits
    rails = ", ".join(f"l{i + 1}={qp[3 + i]:.4f} m" for i in range(3))
    return f"{rails}; allowed {lo:.3f} .. {hi:.3f} m"


def _fmt(name: str, value: float) -> str:
    if name in ("alpha", "beta", "gamma") or name.startswith("theta"):
        return f"{math.degrees(value):.6g} deg"
    return f"{value:.6g} m"
