"""Rates of the closed wrist: the RPS velocity map rho* and its time derivative, closed form.

Given an RPS solution q' (Eq. 4) and the rail rates, this module gives every rate and
acceleration the dynamics needs, exactly (no finite differences), in frame 5:

- the slider rates ``theta_dot = Theta l_dot``: the bearing triangle keeps its sides,
  ``|B_i - B_j|^2 = 3 r^2`` (the forward solver's equations), so
  ``A theta_dot + L l_dot = 0`` with A the cyclic 3x3 side Jacobian whose inverse is
  written out (``rps_fast.forward``); ``Theta = -A^-1 L`` is the theta rows of rho*
  (Eq. 12/16 with the rails given; tests hold it equal to ``rps.velocity_map``);
- the ring's angular velocity ``omega = W l_dot`` and centre velocity ``c_dot = C l_dot``
  from the bearing velocities (B_i = c + 5R13 13b_i is rigid: sum rho_i x B_i_dot = J omega
  with J = sum(|rho_i|^2 I - rho_i rho_i^T)), then (alpha, beta, gamma)_dot of Eq. 3;
- the serial coordinates' rates: q9-q11 = theta_i - pi/2, q12-q14 = l_i and q15-q17, the
  X-Y-Z angles of 9_12R, from the ring's angular velocity relative to rail 1;
- every acceleration as ``(map) l_ddot + (bias)``, the bias being d(rho*)/dt l_dot: the
  sides' second derivative, ``A theta_ddot = -L l_ddot - (velocity products)``.

Arrays are structure-of-arrays: the pose axis N is last, (3, N) for a vector, (3, 3, N)
for a matrix (row, column, pose), so that every line is one numpy pass over the poses.
The coordinates (and so these maps) are the same for both arms (docs/conventions.md).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from meii_model.kinematics.rps import geometry
from meii_model.params import DEFAULT, Params

SLIDER_OFFSET = np.pi / 2  # q9 = theta1 - pi/2 (errata 10)


def cross(a, b):
    """a x b for arrays whose first axis holds the three components (broadcasting)."""
    out = np.empty(np.broadcast_shapes(np.shape(a), np.shape(b)))
    a0, a1, a2, b0, b1, b2 = a[0], a[1], a[2], b[0], b[1], b[2]
    np.multiply(a1, b2, out=out[0])
    out[0] -= a2 * b1
    np.multiply(a2, b0, out=out[1])
    out[1] -= a0 * b2
    np.multiply(a0, b1, out=out[2])
    out[2] -= a1 * b0
    return out


def dot(a, b):
    """a . b over the first axis (three components)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@functools.lru_cache(maxsize=16)
def _constants(params: Params):
    geo = geometry(params)
    c = geo.slider_rot[:, 1, 1].copy()  # cos(alpha5_i)
    s = geo.slider_rot[:, 2, 1].copy()  # sin(alpha5_i)
    return geo.R, geo.a56, c[:, None], s[:, None]


@dataclass(frozen=True, eq=False)
class WristRates:
    """Rates of q9..q17 of the closed wrist, structure-of-arrays (N last).

    ``serial_map`` (9, 3, N): d(q9..q17)/d(l1, l2, l3); ``serial_rate`` (9, N) and
    ``serial_bias`` (9, N): q9..q17 rates and their accelerations at zero rail acceleration
    (d(rho*)/dt l_dot). ``anatomical_map`` (3, 3, N): d(alpha, beta, xc)/d(l), and
    ``anatomical_bias`` (3, N) their accelerations at zero rail acceleration.
    ``theta_map`` (3, 3, N) and ``ring_map`` (6, 3, N) (omega, c_dot in frame 5) are the
    rho*-like maps of the mechanism itself.
    """

    serial_map: np.ndarray
    serial_rate: np.ndarray
    serial_bias: np.ndarray
    anatomical_map: np.ndarray
    anatomical_bias: np.ndarray
    theta_map: np.ndarray
    ring_map: np.ndarray


def _inverse_cyclic(a, b):
    """Rows of the inverse of [[a0, b0, 0], [0, a1, b1], [b2, 0, a2]] (the side Jacobian)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    inv_det = 1.0 / (a0 * a1 * a2 + b0 * b1 * b2)
    return np.stack([
        np.stack([a1 * a2, -b0 * a2, b0 * b1]),
        np.stack([b1 * b2, a0 * a2, -a0 * b1]),
        np.stack([-a1 * b2, b0 * b2, a0 * a1]),
    ]) * inv_det  # fmt: skip


def _euler_yzx_rates(alpha, beta, w):
    """(alpha, beta, gamma)_dot from the angular velocity w (3, ...) of R_Y R_Z R_X (Eq. 3),
    in frame 5: w = e_y a' + R_Y e_z b' + R_Y R_Z e_x g'."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    g = (ca * w[0] - sa * w[2]) / cb
    return np.stack([w[1] - sb * g, sa * w[0] + ca * w[2], g])


def _euler_yzx_bias(alpha, beta, rates):
    """d/dt of (e_y a' + R_Y e_z b' + R_Y R_Z e_x g') at zero angle accelerations."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    zero = np.zeros_like(ca)
    e1 = np.stack([zero, zero + 1.0, zero])
    e2 = np.stack([sa, zero, ca])
    e3 = np.stack([ca * cb, sb, -sa * cb])
    w1, w2 = e1 * rates[0], e2 * rates[1]
    return cross(w1, w2) + cross(w1 + w2, e3 * rates[2])


def _euler_xyz_rates(q15, q16, w):
    """(q15, q16, q17)_dot from the relative angular velocity w (3, ...) of
    9_12R = R_X R_Y R_Z, in frame 9: w = e_x q15' + R_X e_y q16' + R_X R_Y e_z q17'."""
    c15, s15, c16, s16 = np.cos(q15), np.sin(q15), np.cos(q16), np.sin(q16)
    r = (c15 * w[2] - s15 * w[1]) / c16
    return np.stack([w[0] - s16 * r, c15 * w[1] + s15 * w[2], r])


def _euler_xyz_bias(q15, q16, rates):
    c15, s15, c16, s16 = np.cos(q15), np.sin(q15), np.cos(q16), np.sin(q16)
    zero = np.zeros_like(c15)
    e1 = np.stack([zero + 1.0, zero, zero])
    e2 = np.stack([zero, c15, s15])
    e3 = np.stack([s16, -s15 * c16, c15 * c16])
    w1, w2 = e1 * rates[0], e2 * rates[1]
    return cross(w1, w2) + cross(w1 + w2, e3 * rates[2])


def wrist_rates(qp: np.ndarray, q9_17: np.ndarray, rail_rate: np.ndarray,
                params: Params = DEFAULT) -> WristRates:  # fmt: skip
    """The rates of the closed wrist at RPS solutions ``qp`` (N, 12) with serial coordinates
    ``q9_17`` (N, 9) and rail rates ``rail_rate`` (N, 3) (m/s); see :class:`WristRates`."""
    big_r, a56, c, s = _constants(params)
    theta, length = qp[:, 0:3].T, qp[:, 3:6].T
    ldot = rail_rate.T
    st, ct = np.sin(theta), np.cos(theta)
    # Bearings B_i = R_X(alpha5_i) [l sin(theta), R - l cos(theta), a56] and their partials.
    along = big_r - length * ct
    bear = np.stack([length * st, c * along - s * a56, s * along + c * a56])  # (3 xyz, 3 i, N)
    lst = length * st
    d_theta = np.stack([length * ct, c * lst, s * lst])
    d_len = np.stack([st, -c * ct, -s * ct])
    sides = ((0, 1), (1, 2), (2, 0))
    e = np.stack([bear[:, i] - bear[:, j] for i, j in sides], axis=1)  # (3, 3 k, N)
    a = np.stack([dot(e[:, k], d_theta[:, i]) for k, (i, _) in enumerate(sides)])
    b = np.stack([-dot(e[:, k], d_theta[:, j]) for k, (_, j) in enumerate(sides)])
    el = np.stack([dot(e[:, k], d_len[:, i]) for k, (i, _) in enumerate(sides)])
    fl = np.stack([-dot(e[:, k], d_len[:, j]) for k, (_, j) in enumerate(sides)])
    inv = _inverse_cyclic(a, b)  # (3, 3, N)
    # L (3 k, 3 rails): side k = (i, j) has el_k at rail i and fl_k at rail j.
    n = theta.shape[1]
    big_l = np.zeros((3, 3, n))
    for k, (i, j) in enumerate(sides):
        big_l[k, i] = el[k]
        big_l[k, j] = fl[k]
    theta_map = -np.einsum("ikn,kjn->ijn", inv, big_l)
    theta_dot = np.einsum("ijn,jn->in", theta_map, ldot)
    # Bearing velocity maps VB_i (3 xyz, 3 rails) and velocities.
    eye = np.eye(3)[None, :, :, None]
    vb = d_theta[:, :, None, :] * theta_map[None] + d_len[:, :, None, :] * eye
    bdot = d_theta * theta_dot + d_len * ldot  # (3 xyz, 3 i, N)
    # Velocity products of B_i (zero theta and l accelerations).
    acc_local_x = -length * st * theta_dot**2 + 2.0 * ct * theta_dot * ldot
    acc_local_y = length * ct * theta_dot**2 + 2.0 * st * theta_dot * ldot
    bdd0 = np.stack([acc_local_x, c * acc_local_y, s * acc_local_y])
    edot = np.stack([bdot[:, i] - bdot[:, j] for i, j in sides], axis=1)
    rhs = np.stack([-dot(e[:, k], bdd0[:, i] - bdd0[:, j]) - dot(edot[:, k], edot[:, k])
                    for k, (i, j) in enumerate(sides)])  # fmt: skip
    theta_bias = np.einsum("ijn,jn->in", inv, rhs)
    bdd_bias = d_theta * theta_bias + bdd0  # B_i accelerations at zero rail acceleration
    # The ring: rigid through the three bearings.
    centre = bear.mean(axis=1)
    rho = bear - centre[:, None]
    normal = cross(rho[:, 0], rho[:, 1])
    normal = normal / np.sqrt(dot(normal, normal))
    scale = 2.0 / dot(rho, rho).sum(axis=0)  # J^-1 = 2/s (I - n n^T / 2), s = sum |rho|^2

    def j_inverse(v):
        nrm = normal if v.ndim == 2 else normal[:, None]
        return scale * (v - 0.5 * nrm * dot(nrm, v))

    omega_map = j_inverse(sum(cross(rho[:, i, None], vb[:, i]) for i in range(3)))  # (3, 3, N)
    centre_map = vb.mean(axis=1)
    omega = np.einsum("ijn,jn->in", omega_map, ldot)
    centripetal = cross(omega[:, None], cross(omega[:, None], rho))
    omega_bias = j_inverse(sum(cross(rho[:, i], bdd_bias[:, i] - centripetal[:, i])
                               for i in range(3)))  # fmt: skip
    centre_bias = bdd_bias.mean(axis=1)
    # Eq. 3 angles and the anatomical set (alpha, beta, xc).
    alpha, beta = qp[:, 6], qp[:, 7]
    euler_map = _euler_yzx_rates(alpha, beta, omega_map)
    euler_rate = _euler_yzx_rates(alpha, beta, omega)
    euler_bias = _euler_yzx_rates(alpha, beta,
                                  omega_bias - _euler_yzx_bias(alpha, beta, euler_rate))
    anatomical_map = np.stack([euler_map[0], euler_map[1], centre_map[0]])
    anatomical_bias = np.stack([euler_bias[0], euler_bias[1], centre_bias[0]])
    # q15-q17: the ring relative to rail 1, in frame 9 (5_9R = R_X(alpha5) R_Z(q9)).
    n1 = np.array([0.0, -s[0, 0], c[0, 0]])  # slider 1's axis in frame 5
    q9 = q9_17[:, 0]
    cz, sz = np.cos(q9), np.sin(q9)

    def to_frame9(v):  # R_Z(q9)^T R_X(alpha5)^T v
        y = c[0, 0] * v[1] + s[0, 0] * v[2]
        z = -s[0, 0] * v[1] + c[0, 0] * v[2]
        return np.stack([cz * v[0] + sz * y, -sz * v[0] + cz * y, z])

    n1b = n1[:, None, None] if omega_map.ndim == 3 else n1[:, None]
    rel_map = to_frame9(omega_map - n1b * theta_map[0][None])
    q15, q16 = q9_17[:, 6], q9_17[:, 7]
    bearing_map = _euler_xyz_rates(q15, q16, rel_map)
    w_rail = n1[:, None] * theta_dot[0]
    bearing_rate = _euler_xyz_rates(q15, q16, to_frame9(omega - w_rail))
    rel_acc0 = to_frame9(omega_bias - n1[:, None] * theta_bias[0] - cross(w_rail, omega))
    bearing_bias = _euler_xyz_rates(q15, q16,
                                    rel_acc0 - _euler_xyz_bias(q15, q16, bearing_rate))
    eye = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, n))
    serial_map = np.concatenate([theta_map, eye, bearing_map])
    serial_rate = np.concatenate([theta_dot, ldot, bearing_rate])
    serial_bias = np.concatenate([theta_bias, np.zeros((3, n)), bearing_bias])
    return WristRates(serial_map, serial_rate, serial_bias, anatomical_map, anatomical_bias,
                      theta_map, np.concatenate([omega_map, centre_map]))  # fmt: skip


__all__ = ["WristRates", "cross", "dot", "wrist_rates"]
