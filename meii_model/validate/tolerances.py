"""Every tolerance of ``meii-model validate``, each with its reason (docs/validation.md).

The measured worst cases they leave room for are in docs/validation.md; a tolerance is a
bound on a *disagreement* between two descriptions of the same robot, never on a fit.
"""

from __future__ import annotations

import math

#: Frame position (m). Every format carries the same chain written with exact round-trip
#: numbers, so two formats differ only by floating-point round-off (measured below 1e-14 m
#: with the cart 2 m away). 1e-9 m is the accuracy the paper's 9-digit a7/a8 support; a
#: real error (a joint origin off by 0.1 mm) is 1e5 times larger.
POSE_POSITION = 1e-9
#: Frame orientation (rad): the angle of R_a^T R_b, same reasoning as POSE_POSITION.
POSE_ROTATION = 1e-9
#: Loop closure (m): the distance between the two points every closure joins. The serial
#: chain closes the loops of rails 2 and 3 only to 4.5e-10 m, because a7 and a8 carry 9
#: digits (errata 11, docs/kinematics.md); 1e-9 m is twice that residue.
CLOSURE = 1e-9
#: OpenSim's assembler with the rails locked vs our forward solution (rad for q9-q11 and
#: q15-q17; the others are locked). The assembler stops at a constraint error of
#: ``opensim_engine.ASSEMBLY_ACCURACY`` = 1e-10 and the forward problem amplifies that by up
#: to its condition number (<= ASSEMBLY_MAX_CONDITION): at most ~1e-7; measured 3.2e-9 over
#: the 22286 configurations the filters below keep of seeds 0-24 at N = 1000.
ASSEMBLY = 1e-7
#: At most this many configurations go through OpenSim's assembler (3-5 ms each, about
#: 0.4 s): the first ones away from a forward singularity.
ASSEMBLY_SAMPLES = 100
#: A configuration goes through the assembler only when its forward problem is conditioned
#: well enough for the assembler's accuracy to meet ASSEMBLY: cond(psi_q') of Eq. 8 with the
#: rails given at most ASSEMBLY / ASSEMBLY_ACCURACY = 1e-7 / 1e-10. Beyond it the error grows
#: with the condition (5e-6 at cond 8e6), and at cond 2e3-8e3 (|beta| ~ 27 deg, xc ~ 0.04 m)
#: OpenSim can close the loops in another assembly mode (13 of 5000 samples, seeds 0-4).
ASSEMBLY_MAX_CONDITION = 1000.0
#: ... and only when the ring centre is at least this far (m) in front of the sliders' plane:
#: at xc = 0 the working mode meets its mirror image, and OpenSim's assembler, started from
#: the level wrist as our forward solver is, may close the loops in the other mode (0.13-0.62
#: rad off) or fail: among the samples with cond <= 1000 of seeds 0-24 at N = 1000, 155 did,
#: all with xc below 0.011 m. 0.02 m is about twice that. Both filters together skip 11% of
#: the samples.
ASSEMBLY_MIN_XC = 0.02
#: Mass, centre of mass and inertia (relative): exact. Every writer prints the paper's
#: values with the shortest repr that reads back as the same double, so a parsed number that
#: differs from the paper's in any digit is a wrong file, not round-off.
MASS_RELATIVE = 0.0
#: Total mass of a file vs the model's (kg): the stand-in inertials of the massless links
#: (1e-9 kg each, at most 12 in a URDF) add 1.2e-8 kg; a real error (one body's mass lost or
#: doubled) is at least the 0.06 kg of a slider.
TOTAL_MASS = 1e-6
#: Principal moments I_i + I_j >= I_k within this relative slack (of the trace): the
#: triangle inequality holds with equality for a planar body; round-off of the eigenvalues
#: is ~1e-16 relative.
TRIANGLE_SLACK = 1e-12
#: Joint limits, defaults, efforts, damping in every file: exact, for the same reason as
#: MASS_RELATIVE (SI values written with exact round-trip numbers).
COORDINATE_VALUES = 0.0
#: How many configurations the dynamics check computes M(q) and g(q) at (the first ones;
#: ~0.3 ms each for the four sources together).
DYNAMICS_SAMPLES = 20
#: M(q) and g(q) between Pinocchio, OpenSim and the model's own reference (relative to
#: max|M|, max|g| at each configuration): the same exact inertias through different but
#: exact algorithms (CRBA, Simbody's operator, Jacobians) differ by round-off only,
#: measured 8e-16. Rotating any body's COM tensor by 0.3 rad (about an axis it is not
#: symmetric about) changes M by 6e-9 (the 60 g sliders) to 2e-4 (wrist base), a COM moved
#: 1 mm by 5e-6 or more: all far above 1e-12.
DYNAMICS = 1e-12
#: Pairs of files with different stand-in inertials (1e-9 kg, 1e-12 kg m^2 each, docs/urdf.md:
#: the URDF on its 11 massless links, the MJCF on its 7 moving ones, the .osim none): + 11e-9
#: kg on the cart and slide entries of M (max|M| ~13 kg: 8.5e-10 relative, measured) and
#: + 8e-9 kg on the slide's gravity load (6.2e-10 relative, measured). 1e-8 is that
#: perturbation with a margin of 12 (the rotation entries add m r^2 with lever arms r < 1 m,
#: less than the cart's 11e-9 kg). The reference is computed with each file's stand-ins, so
#: every file is also held to DYNAMICS against it.
DYNAMICS_MUJOCO = 1e-8
#: max|M - M^T| / max|M|: OpenSim computes every entry (measured 7e-16); Pinocchio's and
#: MuJoCo's are symmetric by construction.
DYNAMICS_SYMMETRY = 1e-12
#: Positive definite beyond round-off: the smallest eigenvalue of M above this fraction of
#: the largest (eigvalsh's round-off is ~1e-16 of it; measured ratio >= 3.6e-5).
DYNAMICS_DEFINITE = 1e-12
#: The passive drop (checks/drop.py): every loop gap of MuJoCo's 1 s drop from neutral (m).
#: The MJCF's solver settings are chosen to meet it (writers/mjcf.py, measured 3.4e-6 m at worst).
DROP_GAP = 1e-5
#: How far past its range an actuated coordinate may go in the drop: what the lab's stop law
#: (K = 20000, B = 100, ``robot.physics.hard_stops``) lets an impact at the hardware's speed
#: limit do, ``v sqrt(m / K)`` with the largest inertia the joint has (undamped, a bound):
#: 0.4 m/s on 0.65 kg, 2.3 mm, for a rail; 250 deg/s on 0.21 kg m^2, 0.8 deg, for the elbow.
#: Measured in the drop over the subject range, both engines alike (they hold that law):
#: 1.29 mm (a rail falls onto its stop at about 0.46 m/s) and 0.48 deg. (The former 1 mm was
#: met by MuJoCo stops 4-6 times stiffer than the law: docs/mujoco.md.) A lost stop is 50 mm.
STOP_LENGTH = 2e-3
STOP_ANGLE = math.radians(1.0)
#: MuJoCo's drop against OpenSim's, actuated coordinates (rad, m). The files carry the same
#: masses, stops and friction, but not the same friction law: OpenSim's static friction is
#: Table 2's smoothed s tanh(v / v0), which lets a loaded joint creep at v ~ v0, while
#: MuJoCo's frictionloss holds it (docs/mujoco.md). Measured over 1 s: 0.44 deg (the elbow
#: creeps in OpenSim) and 0.95 mm (the rails); a lost stop or a wrong mass is 10 deg or
#: 50 mm. The tolerances are about twice the measured.
DROP_ANGLE = math.radians(1.0)
DROP_LENGTH = 2e-3
#: The MJCF's stops and dry friction as MuJoCo compiles them (``MjcfEngine.soft_law``) against
#: the model's K, B and s / v0 (relative): the writer scales them by the tree's inverse inertia
#: at qpos0, which MuJoCo recomputes (``dof_invweight0``); the two agree to 1.6e-14 (measured,
#: both arms), and a stiffness off by the impedance's (1 - d) is 1e-3.
SOFT_LAW = 1e-9
#: ... and the inertia each of those soft rows adds to its joint while active, over the joint's
#: own at qpos0: d / (1 - d) = 1.0e-3 at the file's impedance d = 0.001 (``mjcf.Simulation``).
SOFT_INERTIA = 2e-3
#: A rotation block's determinant must be +1 within this (a reflection gives -1): the test
#: that the left arm's frames are right-handed.
DETERMINANT = 1e-12
#: Configurations of the friction check (each costs two OpenSim inverse-dynamics solves).
FRICTION_SAMPLES = 20
#: The .osim's friction power against the model's, relative: the same expressions in double
#: precision through OpenSim's force and Jacobian computations, round-off only (measured
#: 1.3e-15, both arms). The bushing's frame on frame 5 turned by 0.3 rad gives 4e-3
#: (measured; tests/validate/test_tamper.py).
FRICTION_POWER = 1e-12


__all__ = [
    "ASSEMBLY", "ASSEMBLY_MAX_CONDITION", "ASSEMBLY_MIN_XC", "ASSEMBLY_SAMPLES", "CLOSURE",
    "COORDINATE_VALUES", "DETERMINANT", "DROP_ANGLE", "DROP_GAP", "DROP_LENGTH", "DYNAMICS",
    "DYNAMICS_DEFINITE", "DYNAMICS_MUJOCO", "DYNAMICS_SAMPLES", "DYNAMICS_SYMMETRY",
    "FRICTION_POWER", "FRICTION_SAMPLES", "MASS_RELATIVE", "POSE_POSITION", "POSE_ROTATION",
    "SOFT_INERTIA", "SOFT_LAW", "STOP_ANGLE", "STOP_LENGTH", "TOTAL_MASS", "TRIANGLE_SLACK",
]  # fmt: skip
