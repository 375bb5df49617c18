"""Closed-chain dynamics speed: M, C u_dot, G, friction and the inverse dynamics together
along a 100,000-frame trajectory within the range of motion.

The trajectory (10 s at 10 kHz): elbow -0.8 + 0.4 sin(2 pi 0.5 t), forearm 0.5 sin(2 pi 0.3 t),
alpha 0.3 sin(2 pi t), beta 0.2 sin(2 pi 1.3 t), xc 0.09 + 0.01 sin(2 pi 0.7 t); u, u_dot and
u_ddot in the actuated set from it (exact derivatives, through the wrist's velocity map).
meii-model's figure includes the forward kinematics of every frame (the RPS solve from the
rails) and the inverse dynamics tau = M u_ddot + C u_dot + G - Q_friction.

Beside it, in the same run, the baseline: the same numbers through OpenSim, one state at a
time, on a slice of the trajectory: set the 11 moving coordinates and their speeds (T u_dot),
``calcM`` and ``calcResidualForceIgnoringConstraints`` with the gravity body forces at
q_ddot = T u_ddot + T_dot u_dot (the open tree's inverse dynamics), both projected with T:
M_u = T^T M T and tau = T^T residual (the projection's numpy time is not counted against
OpenSim, nor are G and the bias apart, which OpenSim would need more calls for). The two
agree (printed); friction is left out of the comparison (OpenSim's file has only the
viscous part).
"""

from __future__ import annotations

import numpy as np

from benchmarks._timing import best_of, print_machine
from meii_model.dynamics import Dynamics
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.robot.model import build_model

N_FRAMES = 100_000
N_BASELINE = 500
TARGET_RATE = 100_000  # frames/s
TARGET_SPEEDUP = 20.0


def trajectory(dyn: Dynamics, n: int = N_FRAMES):
    """u, u_dot, u_ddot (n, 5) in the actuated set."""
    t = np.linspace(0.0, 10.0, n)
    w = 2 * np.pi * np.array([0.5, 0.3, 1.0, 1.3, 0.7])
    amp = np.array([0.4, 0.5, 0.3, 0.2, 0.01])
    mean = np.array([-0.8, 0.0, 0.0, 0.0, 0.09])
    x = mean + amp * np.sin(w * t[:, None])
    dx = amp * w * np.cos(w * t[:, None])
    ddx = -amp * w**2 * np.sin(w * t[:, None])
    state, du, ddu, _, _ = dyn.actuated_motion(x, dx, ddx, "anatomical")
    return state.u, du, ddu


def ours(dyn: Dynamics, u, du, ddu):
    state = dyn.state(u)
    terms = dyn.terms_at(state, du)
    tau = np.einsum("nij,nj->ni", terms.mass, ddu) + terms.bias + terms.gravity - terms.friction
    return terms, tau


def opensim_baseline(model, dyn: Dynamics, u, du, ddu):
    """(seconds in OpenSim, M, tau without friction) per state, projected with T."""
    import tempfile
    import time
    from pathlib import Path

    from meii_model.engines.opensim_engine import opensim_module
    from meii_model.robot.meshes import write_meshes
    from meii_model.writers import osim as osim_writer

    osim = opensim_module()
    with tempfile.TemporaryDirectory() as tmp:
        write_meshes(model, Path(tmp) / "meshes")  # the file's meshes beside it, as a build
        (path,) = osim_writer.write(model, Path(tmp))
        omodel = osim.Model(str(path))
        state = omodel.initSystem()
    coords = omodel.getCoordinateSet()
    coordinates = [coords.get(name) for name in COORDINATE_NAMES]
    moving = [k for k, c in enumerate(coordinates) if not c.getLocked(state)]
    matter = omodel.getMatterSubsystem()
    nu = state.getNU()
    none = osim.Vector(nu, 0.0)
    matrix, residual = osim.Matrix(), osim.Vector()
    # OpenSim's u slots of q1..q18 (probed as the engine does).
    from meii_model.engines.opensim_engine import OpenSimEngine

    chain = dyn.state(u)
    velocity_map = dyn.velocity_map_at(chain)
    qdot = np.einsum("nij,nj->ni", velocity_map, du)
    qddot = np.einsum("nij,nj->ni", velocity_map, ddu) + dyn.accelerations_at(
        chain, du, np.zeros_like(du))  # fmt: skip
    engine = OpenSimEngine.__new__(OpenSimEngine)
    engine.model, engine.state, engine.coordinates = omodel, state, tuple(coordinates)
    slots = list(engine.speed_index)
    n = len(u)
    mass, tau = np.empty((n, 5, 5)), np.empty((n, 5))
    seconds = 0.0
    udot = osim.Vector(nu, 0.0)
    for k in range(n):
        start = time.perf_counter()
        for i in moving:
            coordinates[i].setValue(state, float(chain.q[k, i]), False)
        omodel.realizePosition(state)
        for i in moving:
            coordinates[i].setSpeedValue(state, float(qdot[k, i]))
        omodel.realizeVelocity(state)
        matter.calcM(state, matrix)
        forces = omodel.getGravityBodyForces(state)
        for i in range(18):
            udot.set(slots[i], float(qddot[k, i]))
        matter.calcResidualForceIgnoringConstraints(state, none, forces, udot, residual)
        m_tree, r_tree = matrix.to_numpy(), residual.to_numpy()
        seconds += time.perf_counter() - start
        t = velocity_map[k]
        order = np.array(slots)
        mass[k] = t.T @ m_tree[np.ix_(order, order)] @ t
        tau[k] = t.T @ r_tree[order]
    return seconds, mass, tau


def run() -> list[tuple[str, bool]]:
    print_machine()
    model = build_model("right")
    dyn = Dynamics(model)
    frictionless = Dynamics(model, friction=False)
    u, du, ddu = trajectory(dyn)
    assert np.all(dyn.state(u).status == 0), "the trajectory must stay within the rails' travel"
    seconds, (terms, tau) = best_of(lambda: ours(dyn, u, du, ddu))
    state = dyn.state(u)
    seconds_kin, _ = best_of(lambda: dyn.state(u))
    seconds_terms, _ = best_of(lambda: dyn.terms_at(state, du))
    sl = slice(0, N_FRAMES, N_FRAMES // N_BASELINE)
    runs = [opensim_baseline(model, frictionless, u[sl], du[sl], ddu[sl]) for _ in range(3)]
    base_seconds = min(r[0] for r in runs)  # best of 3, as ours
    _, base_mass, base_tau = runs[-1]
    _, tau_free = ours(frictionless, u[sl], du[sl], ddu[sl])
    mass_error = np.max(np.abs(base_mass - terms.mass[sl])) / np.max(np.abs(terms.mass[sl]))
    tau_error = np.max(np.abs(base_tau - tau_free)) / np.max(np.abs(tau_free))
    rate = N_FRAMES / seconds
    base_rate = N_BASELINE / base_seconds
    speedup = rate / base_rate
    print(f"trajectory: {N_FRAMES:,} frames; best of 3")
    print(f"  meii-model: forward kinematics + M, C u', G, friction, inverse   "
          f"{rate:>12,.0f} frames/s ({seconds:.3f} s)")
    print(f"    of which the RPS solve and serial map   {seconds_kin:.3f} s; the terms "
          f"{seconds_terms:.3f} s")
    print(f"  OpenSim, one state at a time ({N_BASELINE} states, best of 3)"
          f"{base_rate:>12,.0f} frames/s")
    print(f"  speed-up {speedup:.1f}x; agreement with OpenSim: M {mass_error:.1e}, "
          f"tau {tau_error:.1e} (relative)")
    return [
        (f"dynamics >= {TARGET_RATE:,} frames/s (got {rate:,.0f})", rate >= TARGET_RATE),
        (f"dynamics >= {TARGET_SPEEDUP:g}x OpenSim per state (got {speedup:.1f}x)",
         speedup >= TARGET_SPEEDUP),
        (f"agrees with OpenSim to 1e-9 (M {mass_error:.1e}, tau {tau_error:.1e})",
         max(mass_error, tau_error) < 1e-9),
    ]  # fmt: skip
