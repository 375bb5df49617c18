"""The RPS wrist (Section 2.2): closure, Jacobians, velocity and statics maps, solvers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from meii_model.errors import InputError, SolverError
from meii_model.kinematics import rps, rps_fast
from meii_model.kinematics.rps import FORWARD, INVERSE, Status, solve_rps
from meii_model.kinematics.serial import FRAME_LINK, frame_poses, ring_attachment_points
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.params import DEFAULT
from tests.conftest import ALPHA_BETA, XC

KIN = DEFAULT.kin
DEG = math.pi / 180


def _solve_ok(alpha, beta, xc):
    """In a property test: skip poses outside the workspace."""
    sol = solve_rps(np.array([[alpha, beta, xc]]))
    assume(sol.status[0] == Status.OK)
    return sol.q[0]


def _solve(alpha, beta, xc):
    """Outside a property test: the pose must be solvable."""
    return solve_rps([alpha, beta, xc]).q[0]


@settings(max_examples=150, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC, st.floats(-1.5, 0.0), st.floats(-1.5, 1.5))
def test_serial_chain_closes_the_loops(alpha, beta, xc, elbow, forearm):
    """Rails 2 and 3 meet the ring's bearing points; the ring is where the RPS solution says."""
    qp = _solve_ok(alpha, beta, xc)
    q = np.zeros(18)
    q[5], q[7] = elbow, forearm
    q[8:17] = serial_from_rps(qp)[0]
    poses = frame_poses(q, KIN)
    to5 = np.linalg.inv(poses["5"][0])
    ring = to5 @ poses["13"][0]
    points = ring_attachment_points(KIN)
    for frame, i in (("10", 1), ("11", 2)):
        tip = (to5 @ poses[frame][0])[:3, 3]
        np.testing.assert_allclose(tip, ring[:3, :3] @ points[i] + ring[:3, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ring[:3, 3], qp[9:12], rtol=0, atol=1e-9)
    expected = rps.ring_rotation([alpha], [beta], [qp[8]])[0]
    np.testing.assert_allclose(ring[:3, :3], expected, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC)
def test_inverse_solution_satisfies_eq1_and_its_inputs(alpha, beta, xc):
    qp = _solve_ok(alpha, beta, xc)
    assert np.abs(rps.constraints(qp)).max() < 1e-15
    assert (qp[6], qp[7], qp[9]) == (alpha, beta, xc)


@settings(max_examples=40, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC)
def test_constraint_jacobian_matches_central_differences(alpha, beta, xc):
    qp = _solve_ok(alpha, beta, xc) + 0.01  # off the manifold too
    jac = rps.constraint_jacobian(qp)[0]
    eps = 1e-6
    numeric = np.empty((9, 12))
    for k in range(12):
        step = np.zeros(12)
        step[k] = eps
        numeric[:, k] = (rps.constraints(qp + step)[0] - rps.constraints(qp - step)[0]) / (2 * eps)
    np.testing.assert_allclose(jac, numeric, atol=1e-9)


@pytest.mark.parametrize("chosen", [INVERSE, FORWARD, ("alpha", "l2", "xc")])
def test_velocity_map_matches_differences_of_solutions(chosen):
    qp = _solve(12 * DEG, -7 * DEG, 0.1)
    idx = rps.selection_indices(chosen)
    rho = rps.velocity_map(qp, chosen)[0]
    assert rho.shape == (12, 3)
    eps = 1e-6
    for j in range(3):
        plus, minus = qp[list(idx)].copy(), qp[list(idx)].copy()
        plus[j] += eps
        minus[j] -= eps
        q_plus = solve_rps(plus[None], given=chosen, guess=qp[None]).q[0]
        q_minus = solve_rps(minus[None], given=chosen, guess=qp[None]).q[0]
        np.testing.assert_allclose(rho[:, j], (q_plus - q_minus) / (2 * eps), atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC, st.integers(0, 2**32 - 1))
def test_statics_map_does_no_virtual_work(alpha, beta, xc, seed):
    """tau* = rho^T tau_bar: tau* . dq* equals tau_bar . dq_bar for admissible motions."""
    qp = _solve_ok(alpha, beta, xc)
    rng = np.random.default_rng(seed)
    tau_bar = rng.normal(size=9)
    dq_star = rng.normal(size=3)
    tau_star = rps.statics(qp, tau_bar)[0]
    dq = rps.velocity_map(qp)[0] @ dq_star
    dependent = [i for i in range(12) if i not in rps.selection_indices(INVERSE)]
    work = tau_star @ dq_star - tau_bar @ dq[dependent]
    assert abs(work) <= 1e-12 * (1 + np.abs(tau_bar).sum() * np.abs(dq).max())


@settings(max_examples=100, deadline=None)
@given(ALPHA_BETA, ALPHA_BETA, XC)
def test_forward_after_inverse_returns_the_pose(alpha, beta, xc):
    qp = _solve_ok(alpha, beta, xc)
    forward = solve_rps(qp[3:6][None], given=FORWARD)
    assert forward.status[0] == Status.OK
    np.testing.assert_allclose(forward.q[0], qp, atol=1e-11)
    assert forward.residual[0] < 1e-12


def test_batch_equals_single_poses_and_reports_iterations():
    t = np.linspace(0, 2, 500)
    poses = np.stack([0.4 * np.sin(t), 0.3 * np.cos(1.3 * t), 0.095 + 0.01 * np.sin(t)], axis=1)
    batch = solve_rps(poses)
    assert batch.q.shape == (500, 12) and batch.status.shape == (500,)
    for i in (0, 137, 499):
        single = solve_rps(poses[i])
        np.testing.assert_allclose(single.q[0], batch.q[i], rtol=0, atol=1e-15)
    forward = solve_rps(batch.q[:, 3:6], given=FORWARD)
    assert np.all(forward.status == Status.OK)
    assert forward.iterations.max() <= 8 and forward.iterations.min() >= 0
    np.testing.assert_allclose(forward.q, batch.q, atol=1e-11)


def test_threaded_batch_equals_one_thread():
    rng = np.random.default_rng(3)
    n = rps.PARALLEL_MIN_POSES + 7
    poses = np.stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n),
                      rng.uniform(0.06, 0.12, n)], axis=1)  # fmt: skip
    threaded = solve_rps(poses, workers=2)
    serial = solve_rps(poses, workers=1)
    np.testing.assert_array_equal(threaded.q, serial.q)
    np.testing.assert_array_equal(threaded.status, serial.status)
    rails = threaded.q[threaded.ok, 3:6]
    fwd = solve_rps(rails, given=FORWARD, workers=2)
    one_thread = solve_rps(rails, given=FORWARD, workers=1)
    np.testing.assert_array_equal(fwd.status, one_thread.status)
    np.testing.assert_array_equal(fwd.q, one_thread.q)


def test_progress_is_reported_per_chunk_in_order_to_the_end(monkeypatch):
    monkeypatch.setattr(rps, "CHUNK_POSES", 4)
    poses = np.tile([0.1, -0.05, 0.1], (10, 1))
    calls = []
    solved = solve_rps(poses, workers=2, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(4, 10), (8, 10), (10, 10)]
    np.testing.assert_array_equal(solved.q, solve_rps(poses).q)
    calls.clear()
    solve_rps(poses[:3], progress=lambda done, total: calls.append((done, total)))
    assert calls == [(3, 3)]
    with pytest.raises(InputError, match="workers = 0"):
        solve_rps(poses, workers=0)


def test_general_newton_eq13_agrees_with_the_closed_form():
    qp = _solve(10 * DEG, 5 * DEG, 0.1)
    lab = DEFAULT.solver  # the lab's fixed initial guess and iteration budget
    lab_guess = np.array([lab.guess_theta] * 3 + [lab.guess_l] * 3 + [0, 0, 0, lab.guess_xc, 0, 0])
    for chosen in (INVERSE, ("alpha", "l2", "xc"), ("theta1", "beta", "l3")):
        values = qp[list(rps.selection_indices(chosen))]
        q, iterations, converged, _ = rps.solve_newton(values[None], chosen, guess=lab_guess)
        assert converged[0] and iterations[0] <= lab.max_iterations
        np.testing.assert_allclose(q[0], qp, atol=1e-11)


def test_soa_residual_equals_the_constraint_vector():
    rng = np.random.default_rng(0)
    qp = rng.normal(size=(50, 12))
    expected = np.abs(rps.constraints(qp)).max(axis=1)
    np.testing.assert_allclose(rps_fast.max_residual(rps.kernel(), qp), expected, rtol=1e-12)


def test_another_assembly_mode_is_flagged():
    """The mirror image (all theta negated: the ring behind the forearm ring) is a valid
    assembly of the same rails, but not the working mode."""
    qp = _solve(5 * DEG, 3 * DEG, 0.1)
    mirror = qp.copy()
    mirror[0:3] *= -1
    sol = solve_rps(qp[3:6][None], given=FORWARD, guess=mirror[None])
    assert sol.status[0] == Status.OTHER_MODE
    assert sol.q[0, 9] < 0 and np.abs(rps.constraints(sol.q)).max() < 1e-12
    with pytest.raises(SolverError, match="another assembly mode"):
        solve_rps(qp[3:6], given=FORWARD, guess=mirror)
    assert solve_rps(qp[3:6][None], given=FORWARD).status[0] == Status.OK


def test_warm_start_follows_a_trajectory_through_a_hard_pose():
    qp = _solve(20 * DEG, -20 * DEG, 0.1)
    cold = rps.solve_forward(qp[None, 3:6], guess=np.full((1, 12), 0.3), max_iter=3)
    warm = rps.solve_forward(qp[None, 3:6], guess=qp[None] + 1e-4)
    assert warm[1][0] < 4 and warm[2][0]
    assert not cold[2][0]  # a poor start within the same budget does not converge


def test_bad_inputs_give_clear_errors_or_statuses():
    with pytest.raises(SolverError, match="NaN or infinite"):
        solve_rps([math.nan, 0.0, 0.1])
    with pytest.raises(SolverError, match=r"rail length is outside its travel.*0\.050 \.\. 0\.133"):
        solve_rps([0.0, 0.0, 0.125])
    with pytest.raises(SolverError, match="outside its travel"):
        solve_rps([0.1, 0.12, 0.2], given=FORWARD)
    with pytest.raises(SolverError, match=r"outside its travel \(l1=0\.1312 m.*l3=0\.1572 m"):
        solve_rps([80 * DEG, 80 * DEG, 0.1])  # the rails' reason wins over the mode's
    with pytest.raises(SolverError, match="cannot reach this pose"):
        solve_rps([180 * DEG, 0.0, 0.1])  # no gamma closes the loops
    with pytest.raises(SolverError, match="another assembly mode"):
        solve_rps([0.5, -0.5, 0.078])  # rails in travel, beyond the forward singularity
    with pytest.raises(InputError, match="three distinct variables"):
        solve_rps([0, 0, 0], given=("alpha", "alpha", "xc"))
    with pytest.raises(InputError, match="expected"):
        solve_rps(np.zeros((2, 4)))
    batch = solve_rps(np.array([[0, 0, 0.1], [math.nan, 0, 0.1], [0, 0, 0.125], [math.pi, 0, 0.1],
                                [0.5, -0.5, 0.078]]))  # fmt: skip
    assert list(batch.status) == [Status.OK, Status.INVALID_INPUT, Status.RAIL_OUT_OF_TRAVEL,
                                  Status.UNREACHABLE, Status.OTHER_MODE]  # fmt: skip
    assert np.isnan(batch.q[1]).all() and np.isfinite(batch.q[0]).all()


def test_dependent_orientation_choice_is_singular():
    """alpha, beta, gamma are not independent (gamma follows from alpha, beta): psi_q' is
    singular on the whole manifold, and the solver says so instead of returning garbage."""
    qp = _solve(5 * DEG, 3 * DEG, 0.1)
    psi = rps.psi_jacobian(qp, ("alpha", "beta", "gamma"))[0]
    assert np.linalg.cond(psi) > 1e12
    sol = solve_rps(qp[6:9][None], given=("alpha", "beta", "gamma"), guess=qp[None])
    assert sol.status[0] == Status.SINGULAR and np.isnan(sol.q[0]).all()


def test_neutral_pose_is_level_with_equal_rails():
    neutral = rps.neutral_pose()
    np.testing.assert_allclose(neutral[3:6], 0.12, atol=1e-15)
    np.testing.assert_allclose(neutral[6:8], 0.0, atol=1e-12)
    # hardware facts: at alpha = beta = 0 the rails are sqrt(xc^2 + d^2), d = 0.0516152 m
    d = math.sqrt(0.12**2 - neutral[9] ** 2)
    assert d == pytest.approx(0.0516152, abs=5e-7)


def test_frame_link_table_covers_the_wrist():
    assert FRAME_LINK["13"] == "wrist_ring" and FRAME_LINK["9"] == "rail1"


def test_reported_residual_is_the_constraint_vector_of_the_returned_solution():
    rng = np.random.default_rng(5)
    poses = np.stack([rng.uniform(-0.5, 0.5, 300), rng.uniform(-0.5, 0.5, 300),
                      rng.uniform(0.06, 0.12, 300)], axis=1)  # fmt: skip
    for sol in (solve_rps(poses), solve_rps(solve_rps(poses).q[:, 3:6], given=FORWARD)):
        finite = np.isfinite(sol.q).all(axis=1)
        expected = np.abs(rps.constraints(sol.q[finite])).max(axis=1)
        # both at round-off: they agree to the last few ulps of a metre
        np.testing.assert_allclose(sol.residual[finite], expected, rtol=0, atol=2e-16)
    bent = solve_rps(poses).q.copy()
    bent[:, 10] += rng.normal(0, 1e-6, 300)  # move the ring off its solution
    np.testing.assert_allclose(rps_fast.check(rps.kernel(), bent)[0],
                               np.abs(rps.constraints(bent)).max(axis=1), rtol=1e-8, atol=1e-18)


def test_tables_follow_the_parameter_values_not_the_objects():
    """Caches are keyed by the (frozen) parameter set's value: a new set with other values
    never gets the tables of one that was garbage-collected at the same address."""
    from meii_model.params import KinematicParams, Params

    for radius in (0.11, 0.12, 0.13, 0.11):
        params = Params(kin=KinematicParams(R=radius))
        assert radius == rps.geometry(params).R and radius == rps.kernel(params).R
        qp = solve_rps([0.0, 0.0, 0.1], params=params).q
        assert np.abs(rps.constraints(qp, params)).max() < 1e-15
        del params
