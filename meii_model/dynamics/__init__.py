"""Closed-chain dynamics of the MAHI Exo-II, batch first (docs/dynamics.md).

    M(u) u_ddot + C(u, u_dot) u_dot + G(u) = tau + Q_friction(u, u_dot)

for the five actuated coordinates u = (elbow_flexion q6, forearm_pronation q8, l1, l2, l3)
(SI: rad, m), or on request the anatomical set (q6, q8, alpha, beta, xc) of Eq. 4. The
passive coordinates are locked at the model's subject settings (q7 and q18 move masses,
q1 and q5 turn gravity); the wrist's dependent coordinates follow the RPS loop through the
velocity map rho* and its time derivative, in closed form (:mod:`.wrist`).

One source of truth: :class:`Dynamics` reads a :class:`~meii_model.robot.model.RobotModel`, the
model every file is written from: its joints, its bodies' ``Inertial`` and its
``friction`` (Table 2's rows, :class:`~meii_model.robot.model.FrictionSpec`). Gravity is
(0, -9.80665, 0) m/s^2 in frame 0 (y up, as in OpenSim).

Every method takes arrays with a leading N axis ((5,) is one state) and returns the same
leading axis::

    from meii_model.dynamics import Dynamics
    from meii_model.robot.model import build_model

    dyn = Dynamics(build_model("right"))
    M = dyn.mass_matrix(u)              # (N, 5, 5)
    tau = dyn.inverse(u, du, ddu)       # (N, 5): N m for q6, q8; N for the rails
    ddu = dyn.forward(u, du, tau)
    hold = dyn.gravity_compensation(u)
    loads = dyn.constraint_forces(u, du, ddu)  # loop forces, locked joints' loads

May import ``errors``, ``files``, ``params``, ``kinematics`` and ``robot``: the dynamics read
the model the writers translate, never a writer or an engine.
"""

from __future__ import annotations

from meii_model.dynamics.closed_chain import (
    ACTUATED_COORDINATES,
    ANATOMICAL_COORDINATES,
    COORDINATE_SETS,
    UNITS,
    ChainState,
    ClosedChainDynamics,
    LoopForces,
    Terms,
)
from meii_model.dynamics.wrist import WristRates, wrist_rates

#: The public name of the dynamics of one model.
Dynamics = ClosedChainDynamics

__all__ = [
    "ACTUATED_COORDINATES", "ANATOMICAL_COORDINATES", "COORDINATE_SETS", "UNITS",
    "ChainState", "ClosedChainDynamics", "Dynamics", "LoopForces", "Terms", "WristRates",
    "wrist_rates",
]  # fmt: skip
