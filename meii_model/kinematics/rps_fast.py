"""Vectorized kernels of the RPS solvers, written structure-of-arrays for speed.

Every quantity is a contiguous array over the N poses (shape (N,) or (3, N) for the three
rails), so each line is one pass of a numpy ufunc; no per-pose Python and no small-matrix
``einsum``. The formulas are those of :mod:`meii_model.kinematics.rps` (Eq. 1 with
errata 1-3); tests hold both implementations equal.

Notation: for rail i, ``c_i, s_i = cos, sin(alpha5_i)``; the slider plane normal is
``n_i = (0, -s_i, c_i)``; the ring point is ``13b_i = (0, by_i, bz_i)``.
"""

from __future__ import annotations

import numpy as np


class Kernel:
    """Constants of one parameter set, arranged for the kernels."""

    def __init__(self, geo) -> None:
        self.R = geo.R
        self.a56 = geo.a56
        self.c = geo.slider_rot[:, 1, 1].copy()[:, None]  # cos(alpha5_i), (3, 1)
        self.s = geo.slider_rot[:, 2, 1].copy()[:, None]  # sin(alpha5_i)
        self.by = geo.b_points[:, 1].copy()[:, None]
        self.bz = geo.b_points[:, 2].copy()[:, None]
        ny, nz = -self.s[:, 0], self.c[:, 0]
        by, bz = self.by[:, 0], self.bz[:, 0]
        # n_i . R_Y(a) R_Z(b) R_X(g) b_i = A_i cos(g) + B_i sin(g), with A_i and B_i linear in
        # u = (cos b, sin a sin b, cos a): A = CA u, B = CB u.
        self.CA = np.stack([ny * by, nz * by, nz * bz], axis=1)
        self.CB = np.stack([-ny * bz, -nz * bz, nz * by], axis=1)
        self.ny, self.nz = ny[:, None], nz[:, None]
        self.side2 = 3.0 * geo.r * geo.r  # |B_i - B_j|^2 of the equilateral bearing triangle
        corners = [tuple(np.array([c]) for c in point) for point in geo.b_points]
        frame_b = _triangle_frame_3(*corners)
        self.frame_b = np.array([[float(c[0]) for c in axis] for axis in frame_b])  # [axis, xyz]


def inverse(k: Kernel, alpha, beta, xc, checked: bool = False):
    """q' (N, 12) in closed form for alpha, beta, xc (N,); NaN rows where unreachable.

    gamma as derived in :func:`meii_model.kinematics.rps.solve_inverse` (P, Q below), the
    root nearest 0 (the working mode).
    With ``checked``, also returns max|phi| (N,) and the forward Jacobian's determinant
    (N,) of the returned q' (see :func:`check`).
    """
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    sasb = sa * sb
    u = np.stack([cb, sasb, ca])
    coef_a, coef_b = k.CA @ u, k.CB @ u  # (3, N)
    p, q = coef_a.sum(axis=0), coef_b.sum(axis=0)
    with np.errstate(invalid="ignore"):
        delta = np.arccos(3.0 * k.a56 / np.sqrt(p * p + q * q))
    phase = np.arctan2(q, p)  # in (-pi, pi], delta in [0, pi]: wrap each root once
    g1 = phase + delta
    g1 -= (2.0 * np.pi) * (g1 > np.pi)
    g2 = phase - delta
    g2 += (2.0 * np.pi) * (g2 <= -np.pi)
    gamma = np.where(np.abs(g1) <= np.abs(g2), g1, g2)
    cg, sg = np.cos(gamma), np.sin(gamma)
    # n_i . O = a56 - A_i cg - B_i sg; the n_i are equally spaced: N^T N = 3/2 I.
    rhs = k.a56 - coef_a * cg - coef_b * sg
    yc = (2.0 / 3.0) * (k.ny * rhs).sum(axis=0)
    zc = (2.0 / 3.0) * (k.nz * rhs).sum(axis=0)
    bx, by, bz = _bearings_from_pose(k, ca, sa, cb, sb, cg, sg, xc, yc, zc)
    local_y = k.c * by + k.s * bz  # y of R_X(alpha5_i)^T B_i
    along = k.R - local_y
    out = np.empty((12, np.shape(alpha)[0]))
    theta = out[0:3]
    length = out[3:6]
    np.arctan2(bx, along, out=theta)
    np.sqrt(bx * bx + along * along, out=length)
    out[6], out[7], out[8] = alpha, beta, gamma
    out[9], out[10], out[11] = xc, yc, zc
    if not checked:
        return out.T
    # The check of the returned q': the ring side B_i above is a function of exactly the
    # returned alpha, beta, gamma, xc, yc, zc (the same cos/sin, bit for bit); the rail side
    # is recomputed from the returned theta and l.
    st, ct = np.sin(theta), np.cos(theta)
    rail = _bearings_from_rails(k, st, ct, length)
    worst = np.maximum(np.abs(rail[0] - bx), np.abs(rail[1] - by))
    worst = np.maximum(worst, np.abs(rail[2] - bz)).max(axis=0)
    return out.T, worst, _side_det(k, rail, st, ct, length)


def _bearings_from_pose(k: Kernel, ca, sa, cb, sb, cg, sg, xc, yc, zc):
    """B_i = O + R_Y R_Z R_X 13b_i (3 arrays of shape (3, N)); 13b_i has no x component."""
    casb, sasb = ca * sb, sa * sb
    r01 = sa * sg - casb * cg
    r02 = casb * sg + sa * cg
    r11, r12 = cb * cg, -cb * sg
    r21 = sasb * cg + ca * sg
    r22 = ca * cg - sasb * sg
    bx = xc + k.by * r01 + k.bz * r02
    by = yc + k.by * r11 + k.bz * r12
    bz = zc + k.by * r21 + k.bz * r22
    return bx, by, bz


def _bearings_from_rails(k: Kernel, st, ct, length):
    """B_i = R_X(alpha5_i) [l sin(theta), R - l cos(theta), a56] (Eq. 1, rail side)."""
    along = k.R - length * ct
    bx = length * st
    by = k.c * along - k.s * k.a56
    bz = k.s * along + k.c * k.a56
    return bx, by, bz


def max_residual(k: Kernel, qp: np.ndarray) -> np.ndarray:
    """max |phi_i| (N,) over the 9 constraints of Eq. 1, from both sides of the loop."""
    return check(k, qp)[0]


def check(k: Kernel, qp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(max |phi| (N,), det of the forward solver's Jacobian (N,)) at solutions q'.

    The residual is recomputed from q' as returned (both sides of Eq. 1). The determinant
    of d(sides)/d(theta) vanishes where the rails stop determining the ring (a forward
    singularity); its sign tells on which side of that surface a solution lies.
    """
    theta, length = qp[:, 0:3].T, qp[:, 3:6].T
    a, b, g = qp[:, 6], qp[:, 7], qp[:, 8]
    ring = _bearings_from_pose(k, np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g),
                               np.sin(g), qp[:, 9], qp[:, 10], qp[:, 11])  # fmt: skip
    st, ct = np.sin(theta), np.cos(theta)
    rail = _bearings_from_rails(k, st, ct, length)
    worst = np.zeros(qp.shape[0])
    for p_ring, p_rail in zip(ring, rail, strict=True):
        worst = np.maximum(worst, np.abs(p_rail - p_ring).max(axis=0))
    return worst, _side_det(k, rail, st, ct, length)


def _side_det(k: Kernel, rail, st, ct, length) -> np.ndarray:
    bx, by, bz = rail
    lst = length * st
    dbx, dby, dbz = length * ct, k.c * lst, k.s * lst
    a, b, _ = _side_jacobian(bx, by, bz, dbx, dby, dbz)
    return a[0] * a[1] * a[2] + b[0] * b[1] * b[2]


def _side_jacobian(bx, by, bz, dbx, dby, dbz):
    """Entries of d(sides)/d(theta) and the side vectors: side i joins bearing i to i+1;
    ``a[i]`` is its derivative by theta_i, ``b[i]`` by theta_(i+1). Row views, no copies."""
    a, b, sides = [], [], []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        ex, ey, ez = bx[i] - bx[j], by[i] - by[j], bz[i] - bz[j]
        a.append(2.0 * (ex * dbx[i] + ey * dby[i] + ez * dbz[i]))
        b.append(-2.0 * (ex * dbx[j] + ey * dby[j] + ez * dbz[j]))
        sides.append((ex, ey, ez))
    return a, b, sides


def forward(k: Kernel, lengths: np.ndarray, theta0: np.ndarray, tol: float, max_iter: int):
    """Newton-Raphson on theta (3, N) for rails (N, 3); the equations are the bearing
    triangle's squared sides |B_i - B_j|^2 = 3 r^2. Returns q', iterations, converged,
    singular.

    The Jacobian of side (i, i+1) involves theta_i and theta_(i+1) only, so it is
    [[a0, b0, 0], [0, a1, b1], [b2, 0, a2]] and its inverse is written out.
    """
    length = np.ascontiguousarray(lengths.T)
    theta = np.array(theta0.T, dtype=float)
    n = theta.shape[1]
    iterations = np.zeros(n, dtype=np.int64)
    singular = np.zeros(n, dtype=bool)
    converged = np.zeros(n, dtype=bool)
    for _ in range(max_iter + 1):
        st, ct = np.sin(theta), np.cos(theta)
        bx, by, bz = _bearings_from_rails(k, st, ct, length)
        lst = length * st
        dbx, dby, dbz = length * ct, k.c * lst, k.s * lst
        a, b, sides = _side_jacobian(bx, by, bz, dbx, dby, dbz)
        r0, r1, r2 = (ex * ex + ey * ey + ez * ez - k.side2 for ex, ey, ez in sides)
        limit = tol * k.side2
        converged = (np.abs(r0) < limit) & (np.abs(r1) < limit) & (np.abs(r2) < limit)
        if converged.all():
            break
        a0, a1, a2 = a
        b0, b1, b2 = b
        det = a0 * a1 * a2 + b0 * b1 * b2
        scale = np.abs(a0 * a1 * a2) + np.abs(b0 * b1 * b2)
        with np.errstate(invalid="ignore"):
            singular |= ~converged & ~(np.abs(det) > 1e-10 * scale)
        go = ~converged & ~singular
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(go, 1.0 / det, 0.0)
        theta[0] -= (a1 * a2 * r0 - b0 * a2 * r1 + b0 * b1 * r2) * inv
        theta[1] -= (b1 * b2 * r0 + a0 * a2 * r1 - a0 * b1 * r2) * inv
        theta[2] -= (-a1 * b2 * r0 + b0 * b2 * r1 + a0 * a1 * r2) * inv
        iterations += go
    out = np.empty((12, n))
    out[0:3], out[3:6] = theta, length
    _pose_from_bearings(k, bx, by, bz, out)
    return out.T, iterations, converged & ~singular, singular


def side_jacobian_det(k: Kernel, qp: np.ndarray) -> np.ndarray:
    """det of d(sides)/d(theta) (N,) at solutions q' (see :func:`check`)."""
    theta, length = qp[:, 0:3].T, qp[:, 3:6].T
    st, ct = np.sin(theta), np.cos(theta)
    return _side_det(k, _bearings_from_rails(k, st, ct, length), st, ct, length)


def _triangle_frame_3(p0, p1, p2):
    """Orthonormal axes (e1, e2, e3), each a tuple of 3 component arrays, of triangles."""
    d1 = tuple(p1[j] - p0[j] for j in range(3))
    d2 = tuple(p2[j] - p0[j] for j in range(3))
    n1 = np.sqrt(d1[0] ** 2 + d1[1] ** 2 + d1[2] ** 2)
    e1 = tuple(c / n1 for c in d1)
    cr = (d1[1] * d2[2] - d1[2] * d2[1], d1[2] * d2[0] - d1[0] * d2[2],
          d1[0] * d2[1] - d1[1] * d2[0])  # fmt: skip
    n3 = np.sqrt(cr[0] ** 2 + cr[1] ** 2 + cr[2] ** 2)
    e3 = tuple(c / n3 for c in cr)
    e2 = (e3[1] * e1[2] - e3[2] * e1[1], e3[2] * e1[0] - e3[0] * e1[2],
          e3[0] * e1[1] - e3[1] * e1[0])  # fmt: skip
    return e1, e2, e3


def _pose_from_bearings(k: Kernel, bx, by, bz, out: np.ndarray) -> None:
    """Ring centre (mean of B_i: the 13b_i are equally spaced) and alpha, beta, gamma of
    5R13 = F_B F_b^T, F the triangles' frames; written into out[6:12]."""
    pts = [(bx[i], by[i], bz[i]) for i in range(3)]
    frame = _triangle_frame_3(*pts)  # axes of F_B, each (x, y, z) over N
    fb = k.frame_b  # fb[m] = axis m of F_b in frame 13

    def entry(j, col):  # (F_B F_b^T)[j, col] = sum_m F_B[j, m] F_b[col, m]
        return frame[0][j] * fb[0][col] + frame[1][j] * fb[1][col] + frame[2][j] * fb[2][col]

    r00, r10, r20, r11, r12 = entry(0, 0), entry(1, 0), entry(2, 0), entry(1, 1), entry(1, 2)
    out[6] = np.arctan2(-r20, r00)
    out[7] = np.arctan2(r10, np.sqrt(r00 * r00 + r20 * r20))
    out[8] = np.arctan2(-r12, r11)
    out[9] = (bx[0] + bx[1] + bx[2]) / 3.0
    out[10] = (by[0] + by[1] + by[2]) / 3.0
    out[11] = (bz[0] + bz[1] + bz[2]) / 3.0
