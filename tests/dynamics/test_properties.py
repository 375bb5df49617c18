"""Properties of the closed-chain dynamics over the range of motion (hypothesis).

Each compares two independent paths: Jacobians against finite differences of positions or
energies, the closed-form velocity map against the RPS solver's rho* (Eq. 12/16), the
equations of motion against energy bookkeeping along an integration.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.dynamics import Dynamics
from meii_model.dynamics.wrist import cross
from meii_model.kinematics.rps import FORWARD, velocity_map
from meii_model.validate.checks.dynamics import model_dynamics
from tests.dynamics.conftest import poses, rates, relative, sample_states

EXAMPLES = settings(max_examples=25, deadline=None)


@EXAMPLES
@given(poses())
def test_mass_matrix_is_symmetric_positive_definite(frictionless, u):
    mass = frictionless["right"].mass_matrix(u)[0]
    assert np.max(np.abs(mass - mass.T)) <= 1e-14 * np.max(np.abs(mass))
    eigen = np.linalg.eigvalsh(mass)
    assert eigen[0] > 1e-6 * eigen[-1] > 0


@EXAMPLES
@given(poses(), rates())
def test_mass_matrix_rate_minus_twice_coriolis_is_skew(frictionless, u, du):
    """du^T (dM/dt - 2C) du = 0, dM/dt by central differences along du."""
    dyn: Dynamics = frictionless["right"]
    h = 1e-6
    m_dot = (dyn.mass_matrix(u + h * du)[0] - dyn.mass_matrix(u - h * du)[0]) / (2 * h)
    power = du @ m_dot @ du
    bias = dyn.bias(u, du)[0]
    assert abs(power - 2 * du @ bias) <= 1e-6 * max(abs(power), np.max(np.abs(bias)), 1e-9)


@EXAMPLES
@given(poses())
def test_gravity_is_the_gradient_of_the_potential_energy(frictionless, u):
    dyn: Dynamics = frictionless["right"]
    steps = np.diag([1e-4, 1e-4, 1e-5, 1e-5, 1e-5])  # rad, m; fourth-order central stencil
    energy = dyn.potential_energy
    gradient = (8 * (energy(u + steps) - energy(u - steps))
                - (energy(u + 2 * steps) - energy(u - 2 * steps))) / (12 * np.diag(steps))
    gravity = dyn.gravity(u)[0]
    assert np.max(np.abs(gradient - gravity)) <= 1e-6 * np.max(np.abs(gravity))


@settings(max_examples=10, deadline=None)
@given(poses(), rates())
def test_bias_is_the_lagrangian_one(frictionless, u, du):
    """C du = dM/dt du - d/du (du^T M du) / 2, both by central differences."""
    dyn: Dynamics = frictionless["right"]
    h = 1e-6
    m_dot = (dyn.mass_matrix(u + h * du)[0] - dyn.mass_matrix(u - h * du)[0]) / (2 * h)
    steps = np.eye(5) * h
    quad = [(dyn.kinetic_energy(u + e, du) - dyn.kinetic_energy(u - e, du))[0] / (2 * h)
            for e in steps]  # fmt: skip
    expected = m_dot @ du - np.array(quad)
    bias = dyn.bias(u, du)[0]
    assert np.max(np.abs(bias - expected)) <= 1e-5 * max(np.max(np.abs(bias)), 1e-6)


def test_velocity_map_is_the_rps_velocity_map(frictionless):
    """The serial rows q9-q14 of T equal rho* of the RPS solver (rails given), and the
    anatomical rows equal its alpha, beta, xc rows."""
    dyn: Dynamics = frictionless["right"]
    u, _, _ = sample_states(dyn, 40, seed=6)
    state = dyn.state(u)
    rho = velocity_map(state.qp, FORWARD)  # (N, 12, 3)
    t = dyn.velocity_map_at(state)
    assert np.max(np.abs(t[:, 8:11, 2:5] - rho[:, 0:3])) < 1e-10
    assert np.max(np.abs(t[:, 11:14, 2:5] - np.eye(3))) == 0
    k = dyn.wrist_map_at(state)
    assert np.max(np.abs(k - rho[:, [6, 7, 9]])) < 1e-10


def test_closure_points_move_together(frictionless, models):
    """At every sampled state the two points of each loop closure have the same velocity
    Jacobian and the same acceleration at zero u_ddot: T and T_dot keep the loops closed."""
    dyn: Dynamics = frictionless["right"]
    model = models["right"]
    u, du, _ = sample_states(dyn, 40, seed=7)
    links = dyn.link_motion(dyn.state(u), du)
    for closure in model.closures:
        ends = []
        for body, point in ((closure.body_1, closure.point_1), (closure.body_2, closure.point_2)):
            base, transform = dyn.static_link(body)
            local = transform[:3, :3] @ point + transform[:3, 3]
            link = links[base]
            r = np.einsum("ijn,j->in", link.R, local)
            jacobian = link.Jv + cross(link.Jw, r[:, None])
            acc = link.a0 + cross(link.al0, r) + cross(link.w, cross(link.w, r))
            ends.append((link.o + r, jacobian, acc))
        (p1, j1, a1), (p2, j2, a2) = ends
        assert np.max(np.abs(p1 - p2)) < 1e-12
        assert np.max(np.abs(j1 - j2)) < 1e-12
        assert np.max(np.abs(a1 - a2)) < 1e-10 * max(1.0, np.max(np.abs(a1)))


def test_equals_the_open_tree_projected_by_the_velocity_map(models):
    """M = T^T M_tree T and G = T^T g_tree with the open tree's M and g of validation
    (a separate implementation), at settings that move masses and turn gravity."""
    from meii_model.robot.model import build_model
    from meii_model.robot.subject import SubjectSettings

    subject = SubjectSettings(cart_rotation=0.4, shoulder_abduction=-0.3, counterweight=0.08,
                              handle_position=0.02, slide_height=0.2)  # fmt: skip
    model = build_model("right", subject)
    dyn = Dynamics(model, friction=False)
    u, _, _ = sample_states(dyn, 20, seed=8)
    state = dyn.state(u)
    t = dyn.velocity_map_at(state)
    mass_tree, gravity_tree = model_dynamics(model, state.q)
    mass = np.einsum("nki,nkl,nlj->nij", t, mass_tree, t)
    gravity = np.einsum("nki,nk->ni", t, gravity_tree)
    assert relative(dyn.mass_matrix(u), mass) < 1e-12
    assert relative(dyn.gravity(u), gravity) < 1e-12


@settings(max_examples=15, deadline=None)
@given(poses(), rates(), st.lists(st.floats(-1, 1), min_size=5, max_size=5))
def test_forward_inverts_inverse_in_both_coordinate_sets(dynamics, u, du, accel):
    dyn: Dynamics = dynamics["right"]
    ddu = np.array(accel) * 3.0
    tau = dyn.inverse(u, du, ddu)
    assert relative(dyn.forward(u, du, tau), ddu, floor=1.0) < 1e-9
    state = dyn.state(u)
    x = np.column_stack([u[:2][None], state.qp[:, [6, 7, 9]]])
    tau_x = dyn.inverse(x, du, ddu, coordinates="anatomical")
    assert relative(dyn.forward(x, du, tau_x, coordinates="anatomical"), ddu, floor=1.0) < 1e-9


def test_anatomical_forces_do_the_same_virtual_work(dynamics):
    """tau_x . dx = tau_u . du for the same motion given in either set."""
    dyn: Dynamics = dynamics["right"]
    u, du, ddu = sample_states(dyn, 30, seed=9)
    state = dyn.state(u)
    x = np.column_stack([u[:, :2], state.qp[:, [6, 7, 9]]])
    dx, ddx = dyn.anatomical_rates_at(state, du, ddu)
    tau_u = dyn.inverse(u, du, ddu)
    tau_x = dyn.inverse(x, dx, ddx, coordinates="anatomical")
    power_u, power_x = np.sum(tau_u * du, axis=1), np.sum(tau_x * dx, axis=1)
    assert np.max(np.abs(power_x - power_u)) < 1e-9 * np.max(np.abs(power_u))
    # and the same state's M, in either set, gives the same kinetic energy
    kinetic_u = dyn.kinetic_energy(u, du)
    kinetic_x = dyn.kinetic_energy(x, dx, coordinates="anatomical")
    assert relative(kinetic_x, kinetic_u) < 1e-12


# --------------------------------------------------------------------------------------
# Energy along a simulation.

STIFFNESS = np.array([4.0, 1.0, 40.0, 40.0, 40.0])  # N m/rad, N/m
#: Two starts (anatomical set: rad, rad, rad, rad, m) well inside the range and clear of
#: the forward singularity, and their rates (actuated set: rad/s, m/s).
STARTS = np.array([[-0.6, 0.3, 0.1, -0.1, 0.09], [-1.0, -0.5, -0.15, 0.1, 0.1]])
START_RATES = np.array([[0.3, -0.3, 0.005, -0.004, 0.003], [-0.2, 0.4, -0.004, 0.002, 0.005]])


def _spring_run(dyn: Dynamics, duration: float):
    """Integrate M u_ddot + C u_dot + G = tau + Q_f from STARTS with the conservative
    actuator forces tau = G(u0) - K (u - u0) (DOP853, rtol 1e-12, atol 1e-10), carrying the
    friction's work W = int u_dot . Q_f dt. Returns (E - E(0) - W) at 11 instants and W at
    the end, per start; E = kinetic + gravity + the actuators' potential."""
    from scipy.integrate import solve_ivp

    u0 = dyn.state(STARTS, "anatomical").u
    hold = dyn.gravity(u0)
    k = len(u0)

    def split(y):
        return y[: 5 * k].reshape(k, 5), y[5 * k: 10 * k].reshape(k, 5)

    def rhs(_, y):
        u, du = split(y)
        terms = dyn.terms(u, du)
        force = hold - STIFFNESS * (u - u0) + terms.friction - terms.bias - terms.gravity
        ddu = np.linalg.solve(terms.mass, force[..., None])[..., 0]
        return np.concatenate([du.ravel(), ddu.ravel(), np.sum(du * terms.friction, axis=1)])

    def energy(y):
        u, du = split(y)
        actuators = 0.5 * np.sum(STIFFNESS * (u - u0) ** 2, axis=1) - np.sum((u - u0) * hold, 1)
        return dyn.kinetic_energy(u, du) + dyn.potential_energy(u) + actuators

    y0 = np.concatenate([u0.ravel(), START_RATES.ravel(), np.zeros(k)])
    sol = solve_ivp(rhs, (0.0, duration), y0, method="DOP853", rtol=1e-12, atol=1e-10,
                    t_eval=np.linspace(0, duration, 11))  # fmt: skip
    assert sol.success
    energies = np.array([energy(y) for y in sol.y.T])
    work = sol.y[10 * k:].T
    moved = np.abs(split(sol.y[:, -1])[0] - u0).max()
    assert moved > 1e-3  # it did swing
    return energies - energies[0] - work, work[-1]


@pytest.mark.slow
def test_energy_is_conserved_without_friction(frictionless):
    """Drift below 1e-8 J over 1 s."""
    balance, work = _spring_run(frictionless["right"], 1.0)
    assert np.all(work == 0)
    assert np.max(np.abs(balance)) < 1e-8


@pytest.mark.slow
def test_energy_changes_by_the_friction_work(models):
    """With Table 2's friction (v0 raised to 0.2 rad/s so that the integration stays
    quick), the energy changes by exactly the work the friction does, over 0.15 s (the
    swing crosses the ramp's ends, where the integrator slows, in its first tenth)."""
    model = models["right"]
    friction = tuple(replace(spec, smoothing_velocity=0.2) for spec in model.friction)
    balance, work = _spring_run(Dynamics(model, friction=friction), 0.15)
    assert np.all(work < -1e-3)  # the friction took energy out
    assert np.max(np.abs(balance)) < 1e-8
