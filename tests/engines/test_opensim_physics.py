"""The simulated robot in OpenSim: stops, friction, the recommended integrator, and the
route from a recording to OpenSim analyses (both arms, real OpenSim runs)."""

from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("opensim")

from meii_model.commands.build import build  # noqa: E402
from meii_model.commands.motion import convert  # noqa: E402
from meii_model.engines import opensim_analysis  # noqa: E402
from meii_model.engines.opensim_simulation import LOOP_TOLERANCE, simulate  # noqa: E402
from meii_model.robot import physics  # noqa: E402
from meii_model.robot.model import build_model  # noqa: E402
from meii_model.validate import tolerances  # noqa: E402
from tests.conftest import REPO  # noqa: E402

ARMS = ("right", "left")
FRICTION = ("elbow_flexion_friction", "forearm_pronation_friction", "wrist_alpha_friction",
            "wrist_beta_friction")  # fmt: skip


@pytest.fixture(scope="session")
def osim_builds(tmp_path_factory):
    root = tmp_path_factory.mktemp("physics_builds")
    return {arm: build(arm, out=root / arm, formats=("osim",)).out_dir for arm in ARMS}


@pytest.fixture(scope="session")
def drops(osim_builds):
    """arm -> a 0.5 s passive drop from neutral at the recommended settings (the wrist lands
    on rail 1's stop by 0.06 s and is at rest by 0.3 s; benchmarks/bench_opensim.py runs the
    whole second)."""
    return {arm: simulate(osim_builds[arm] / "meii_exo.osim", 0.5) for arm in ARMS}


def _excursion(model, sim):
    """coordinate -> how far beyond its range it went (rad or m)."""
    out = {}
    for spec in model.coordinates:
        if spec.role == "actuated":
            v = sim.coordinate(spec.name)
            out[spec.name] = max(spec.lower - v.min(), v.max() - spec.upper, 0.0)
    return out


@pytest.mark.parametrize("arm", ARMS)
def test_passive_drop_stays_within_the_stops_with_the_loops_closed(drops, arm):
    model, sim = build_model(arm), drops[arm]
    assert sim.log == ""
    over = _excursion(model, sim)
    for name, value in over.items():
        limit = tolerances.STOP_LENGTH if name.startswith("rail") else tolerances.STOP_ANGLE
        assert value <= limit, (name, value)
    # The wrist does fall onto a rail's stop (rail 1 reaches its upper limit).
    assert sim.coordinate("rail1_translation").max() > model.coordinate("rail1_translation").upper
    assert sim.loop_gap.max() < LOOP_TOLERANCE
    # passive: friction and the stops' damping only dissipate (the energy counts the stops'
    # springs, which OpenSim does not: opensim_simulation.stop_springs)
    assert np.all(np.diff(sim.energy) < 1e-6)


def test_the_drop_loses_energy_exactly_as_its_friction_and_stops_say(osim_builds):
    """E(0) - E(t) equals the work of Table 2's friction (the model's law, the wrist rows
    about alpha and beta) and of the stops' dissipation (their force minus their spring's),
    integrated along the trajectory: no force in the file does work the model does not give
    it."""
    from meii_model.kinematics.rps import VARIABLE_INDEX
    from meii_model.kinematics.velocities import coordinate_velocity_map
    from meii_model.validate.checks.friction import model_power

    model = build_model("right")
    sim = simulate(osim_builds["right"] / "meii_exo.osim", 0.2, interval=5e-4)
    names = [c.name for c in model.coordinates]
    power = []
    for q, u, jac in zip(sim.q, sim.u, coordinate_velocity_map(sim.q), strict=True):
        independent = np.linalg.lstsq(jac, u, rcond=None)[0]  # q6, q8, alpha, beta, xc rates
        qp_dot = np.zeros(12)
        qp_dot[VARIABLE_INDEX["alpha"]], qp_dot[VARIABLE_INDEX["beta"]] = independent[2:4]
        p = model_power(model, q, u, qp_dot)
        for stop in physics.hard_stops(model):
            k = names.index(stop.coordinate)
            p += float(stop.force(q[k], u[k]) - stop.force(q[k], 0.0)) * u[k]
        power.append(p)
    power = np.array(power)
    work = np.sum((power[1:] + power[:-1]) / 2 * np.diff(sim.time))
    lost = sim.energy[-1] - sim.energy[0]
    assert sim.coordinate("rail1_translation").max() > physics.hard_stops(model)[2].upper
    assert lost < 0 and work == pytest.approx(lost, rel=1e-2)  # trapezoid rule at 0.5 ms


def test_the_stops_alone_hold_the_joints(osim_builds):
    """Friction off: the fall is faster, and the stops still stop it near the limits."""
    model = build_model("right")
    sim = simulate(osim_builds["right"] / "meii_exo.osim", 0.5, disabled=FRICTION)
    over = _excursion(model, sim)
    elbow = sim.coordinate("elbow_flexion")
    assert elbow.max() > model.coordinate("elbow_flexion").upper  # it reached the stop
    assert over["elbow_flexion"] < math.radians(0.2)
    assert max(over[r] for r in physics.RAILS) < 3e-3
    # resting on the stop: the end is within the static deflection of K = 20000
    assert abs(elbow[-1] - model.coordinate("elbow_flexion").upper) < math.radians(0.1)


def _friction_power(path, q, u, only, qp_dot):
    """Power (W) of the named forces as OpenSim applies them (validation's own probe)."""
    from meii_model.engines.opensim_engine import load
    from meii_model.validate.checks.friction import opensim_power

    return opensim_power(load(path), q, u, sorted(only), qp_dot)


@pytest.mark.parametrize("arm", ARMS)
def test_osim_friction_is_table2(osim_builds, arm):
    """Elbow and forearm rows exactly, inside their static ramp too; the wrist rows exactly
    about alpha and beta (on the wrist body), at a tilted wrist moving on all three rails."""
    from meii_model.kinematics.rps import FORWARD, solve_rps, velocity_map
    from meii_model.kinematics.serial_map import serial_from_rps
    from meii_model.kinematics.velocities import serial_rates

    model = build_model(arm)
    path = osim_builds[arm] / "meii_exo.osim"
    qp = solve_rps([math.radians(12), math.radians(-8), 0.095]).q[0]
    q = model.default_q.copy()
    q[8:17] = serial_from_rps(qp)[0]
    q[5], q[7] = -0.4, 0.3
    rails_dot = np.array([0.03, -0.02, 0.01])
    qp_dot = velocity_map(qp[None], FORWARD)[0] @ rails_dot
    u = np.zeros(18)
    u[5], u[7] = 0.7, -0.0013  # the forearm inside its static ramp (|v| < v0)
    u[8:17] = serial_rates(qp[None], qp_dot[None])[0]
    rows = {row.variable: row for row in model.friction}
    for force, name in (("elbow_flexion_friction", "elbow_flexion"),
                        ("forearm_pronation_friction", "forearm_pronation")):  # fmt: skip
        speed = u[[c.name for c in model.coordinates].index(name)]
        want = float(rows[name].torque(speed)) * speed
        assert _friction_power(path, q, u, {force}, qp_dot) == pytest.approx(want, rel=1e-12)
    alpha_dot, beta_dot = qp_dot[6], qp_dot[7]
    want = (float(rows["alpha"].torque(alpha_dot)) * alpha_dot
            + float(rows["beta"].torque(beta_dot)) * beta_dot)  # fmt: skip
    wrist = {"wrist_alpha_friction", "wrist_beta_friction"}
    assert _friction_power(path, q, u, wrist, qp_dot) == pytest.approx(want, rel=1e-12)


def test_rail_rows_are_exact_for_one_rail_alone_below_and_beyond_the_ramps():
    """At the neutral pose, one rail moving alone: each rail's row equals Table 2's wrist
    rows about alpha and beta (through the velocity map) below every row's ramp (the slope
    at rest is kept) and beyond them all (the sum of the static terms); in between, the one
    ramp stays within the rows' (a sum of ramps and one ramp with the same ends)."""
    model = build_model("right")
    jac = physics.wrist_jacobian(model)
    rows = physics.rps_friction(model)
    for i, rail in enumerate(physics.rail_friction(model)):
        ramps = [row.smoothing_velocity / abs(j) for row, j in zip(rows, jac[:, i], strict=True)]
        assert min(ramps) <= rail.smoothing_velocity <= max(ramps)

        def exact(v, i=i):
            rates = jac[:, i] * v
            return sum(float(row.torque(r)) * j for row, r, j in zip(rows, rates, jac[:, i],
                                                                     strict=True))  # fmt: skip

        for v in (-0.05, -0.3 * min(ramps), 0.5 * min(ramps), 2 * max(ramps), 0.02):
            assert float(rail.torque(v)) == pytest.approx(exact(v), rel=1e-12, abs=1e-15)
        for v in np.linspace(min(ramps), max(ramps), 7):
            assert abs(float(rail.torque(v)) - exact(v)) <= rail.static * 0.5


@pytest.mark.parametrize("arm", ARMS)
def test_a_rails_builds_osim_and_mjcf_carry_the_same_law_on_each_rail(tmp_path, arm):
    """``--wrist-friction rails``: the force OpenSim applies on each rail, at a tilted wrist
    moving on all three rails (one inside its ramp), is ``-(b v + s sat(v / v0))`` with b
    and s MuJoCo's damping and frictionloss on that rail and v0 from the ramp MuJoCo
    compiles (``s / v0``); no other force of the file acts on the wrist."""
    from meii_model.engines import mjcf_engine
    from meii_model.kinematics.rps import FORWARD, solve_rps, velocity_map
    from meii_model.kinematics.serial import COORDINATE_NAMES
    from meii_model.kinematics.serial_map import serial_from_rps
    from meii_model.kinematics.velocities import serial_rates
    from meii_model.writers import WriteOptions

    folder = build(arm, out=tmp_path / arm, formats=("osim", "mjcf"),
                   options=WriteOptions(wrist_friction="rails")).out_dir  # fmt: skip
    engine = mjcf_engine.load(folder / "meii_exo.xml", meshes=False)
    qp = solve_rps([math.radians(12), math.radians(-8), 0.095]).q[0]
    q = build_model(arm).default_q.copy()
    q[8:17] = serial_from_rps(qp)[0]
    qp_dot = velocity_map(qp[None], FORWARD)[0] @ np.array([0.03, -0.0002, 0.01])
    u = np.zeros(18)
    u[8:17] = serial_rates(qp[None], qp_dot[None])[0]
    for rail in physics.RAILS:
        law = engine.soft_law(rail)
        assert law["viscous"] > 0 and law["frictionloss"] > 0
        v = u[COORDINATE_NAMES.index(rail)]
        ramp = min(1.0, max(-1.0, v * law["friction_ramp"] / law["frictionloss"]))
        want = -(law["viscous"] * v + law["frictionloss"] * ramp) * v
        have = _friction_power(folder / "meii_exo.osim", q, u, {f"{rail}_friction"}, qp_dot)
        assert have == pytest.approx(want, rel=1e-9)
    law = engine.soft_law("rail2_translation")  # rail 2 moves inside its ramp
    assert abs(u[COORDINATE_NAMES.index("rail2_translation")]) * law["friction_ramp"] < (
        law["frictionloss"])


def test_a_rails_builds_states_file_is_every_state_of_its_osim(tmp_path):
    """``--wrist-friction rails``: q1..q18's values and speeds are every state variable of
    the file (its friction forces have none), so OpenSim makes states of every row."""
    from meii_model.writers import WriteOptions

    folder = build("right", out=tmp_path / "rails", formats=("osim",),
                   options=WriteOptions(wrist_friction="rails")).out_dir  # fmt: skip
    mot, states = tmp_path / "trial.mot", tmp_path / "trial_states.sto"
    convert(REPO / "examples" / "trial_encoders.csv", folder, mot, states_path=states)
    osim = opensim_analysis.opensim_module()
    model = osim.Model(str(folder / "meii_exo.osim"))
    state = model.initSystem()
    assert state.getNY() == 36
    labels = list(osim.TimeSeriesTable(str(states)).getColumnLabels())
    assert len(labels) == 36
    trajectory = list(opensim_analysis.states_trajectory(model, states))
    assert len(trajectory) == 200


@pytest.fixture(scope="session")
def route(osim_builds, tmp_path_factory):
    out = {}
    for arm in ARMS:
        folder = tmp_path_factory.mktemp(f"route_{arm}")
        mot, states = folder / "trial.mot", folder / "trial_states.sto"
        convert(REPO / "examples" / "trial_encoders.csv", osim_builds[arm], mot,
                states_path=states)  # fmt: skip
        out[arm] = (folder, mot, states)
    return out


@pytest.mark.parametrize("arm", ARMS)
def test_states_file_route_to_reporter_and_analyze_tool(osim_builds, route, arm):
    folder, mot, states = route[arm]
    model = build_model(arm)
    labels, values, log = opensim_analysis.report(osim_builds[arm] / "meii_exo.osim", states)
    assert log == "" and values.shape[0] == 200 and np.all(np.isfinite(values))
    # The reporter's body positions are the model's own forward kinematics of the motion.
    table = opensim_analysis.read_table(states)
    q = table[1][:, :18]
    poses = model.link_poses(q)
    ring = labels.index("/bodyset/wrist_ring|position")
    assert np.max(np.abs(values[:, ring] - poses["wrist_ring"][:, :3, 3])) < 1e-12
    # Speeds are consistent with the loops: the ring's velocity from the states equals the
    # time derivative of its position (central differences inside the recording).
    speed = values[:, labels.index("/bodyset/wrist_ring|linear_velocity")]
    t = np.array(opensim_analysis.opensim_module().TimeSeriesTable(str(states))
                 .getIndependentColumn())  # fmt: skip
    numeric = np.gradient(poses["wrist_ring"][:, :3, 3], t, axis=0)
    assert np.max(np.abs(speed[5:-5] - numeric[5:-5])) < 1e-2 * np.max(np.abs(numeric))
    # ... and exactly consistent with the loops: OpenSim's velocity constraint errors vanish.
    osim = opensim_analysis.opensim_module()
    full = osim.Model(str(osim_builds[arm] / "meii_exo.osim"))
    full.initSystem()
    for state in opensim_analysis.states_trajectory(full, states):
        full.realizeVelocity(state)
        assert np.max(np.abs(state.getQErr().to_numpy())) < 5e-12
        # the loops' and the wrist body's weld's velocity errors: the file's 12 digits
        assert np.max(np.abs(state.getUErr().to_numpy())) < 5e-12
    api, api_log = opensim_analysis.analyze(osim_builds[arm] / "meii_exo.osim", states,
                                            folder / "api")  # fmt: skip
    xml, xml_log = opensim_analysis.run_setup(folder / "trial_analyze.xml")
    assert api_log == "" and xml_log == ""
    (names, a), (_, b) = opensim_analysis.read_table(api), opensim_analysis.read_table(xml)
    assert np.all(np.isfinite(a)) and np.allclose(a, b, rtol=1e-14, atol=1e-15)
    x = names.index("wrist_ring_X")
    ring = poses["wrist_ring"]  # BodyKinematics reports the centre of mass in ground
    com = ring[:, :3, 3] + ring[:, :3, :3] @ model.body("wrist_ring").inertial.com
    assert np.max(np.abs(a[:, x:x + 3] - com)) < 1e-12


def test_example_script_simulates_a_build_within_the_effort_limits(osim_builds):
    """A control of 3 on the elbow asks for 30 N m, which OpenSim would apply (below); the
    example's controller applies the actuator's bound, 1: the motor's 10 N m."""
    script = REPO / "examples" / "simulate_opensim.py"
    result = subprocess.run(
        [sys.executable, str(script), str(osim_builds["right"]), "--duration", "0.05",
         "--control", "elbow_flexion_actuator=3"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "control 3 asked, 1 applied (bounds -1 .. 1), 10 N m or N" in result.stdout
    assert "loop gap" in result.stdout


def test_opensim_applies_a_control_beyond_its_bounds_and_the_bounded_controller_does_not(
        osim_builds):  # fmt: skip
    """What OpenSim 4.6 does with a CoordinateActuator's min_control / max_control in a
    forward simulation: nothing (a control of 3 applies 3 times optimal_force);
    ``bounded_controller`` clips it to the bound (both arms' files hold the same actuators)."""
    from meii_model.engines.opensim_engine import opensim_module
    from meii_model.engines.opensim_simulation import bounded_controller

    osim = opensim_module()
    for arm in ARMS:
        applied = {}
        for bounded in (False, True):
            model = osim.Model(str(osim_builds[arm] / "meii_exo.osim"))
            controls = {"elbow_flexion_actuator": 3.0, "rail2_translation_actuator": -2.0}
            if bounded:
                bounded_controller(model, controls)
            else:
                controller = osim.PrescribedController()
                for name, value in controls.items():
                    controller.addActuator(model.getActuators().get(name))
                    controller.prescribeControlForActuator(name, osim.Constant(value))
                model.addController(controller)
            state = model.initSystem()
            model.realizeDynamics(state)
            applied[bounded] = {name: osim.ScalarActuator.safeDownCast(
                model.getActuators().get(name)).getActuation(state) for name in controls}
        assert applied[False] == pytest.approx({"elbow_flexion_actuator": 30.0,
                                                "rail2_translation_actuator": -100.0})
        assert applied[True] == pytest.approx({"elbow_flexion_actuator": 10.0,
                                               "rail2_translation_actuator": -50.0})


def test_motion_command_writes_the_states_and_the_setup(osim_builds, tmp_path):
    from click.testing import CliRunner

    from meii_model_cli.main import cli

    mot, states = tmp_path / "trial.mot", tmp_path / "states.sto"
    result = CliRunner().invoke(cli, [
        "motion", str(REPO / "examples" / "trial_encoders.csv"), "--model",
        str(osim_builds["left"]), "-o", str(mot), "--states", str(states)])  # fmt: skip
    assert result.exit_code == 0, result.output
    labels, values = opensim_analysis.read_table(states)
    # the values and speeds of q1..q18 and of the wrist body's six coordinates
    assert len(labels) == 48 and values.shape == (200, 48)
    assert labels[0] == "/jointset/cart/cart_rotation/value"
    assert labels[18] == "/jointset/wrist_rps/wrist_xc/value"
    assert labels[47] == "/jointset/wrist_rps/wrist_gamma/speed"
    assert (tmp_path / "trial_analyze.xml").is_file()
    assert (tmp_path / "trial_analysis.osim").is_file()


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"disabled": ("elbow_friction",)}, "disabled: 'elbow_friction' is not a force of"),
    ({"integrator": "CPODES"}, "integrator 'CPODES': one of"),
    ({"controls": {"elbow_flexion_actuator": float("nan")}}, "finite numbers are allowed"),
    ({"controls": {"elbow_actuator": 1.0}}, "'elbow_actuator' is not an actuator"),
], ids=["unknown force", "unknown integrator", "NaN control", "unknown actuator"])
def test_bad_simulation_settings_are_one_line_refusals_not_retries(osim_builds, kwargs, message):
    """Bad settings are the caller's, not the integrator's: an InputError naming them,
    never a run of the fallback integrator."""
    from meii_model.errors import InputError

    with pytest.raises(InputError, match=re.escape(message)):
        simulate(osim_builds["right"] / "meii_exo.osim", 0.01, **kwargs)


def test_a_build_folder_is_not_a_model_file(osim_builds):
    from meii_model.errors import InputError

    with pytest.raises(InputError, match="not a .osim file .a build folder: .*meii_exo.osim"):
        simulate(osim_builds["right"], 0.01)
