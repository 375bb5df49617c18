"""The simulated robot in OpenSim: stops, friction, the recommended integrator, and the
route from a recording to OpenSim analyses (both arms, real OpenSim runs)."""

from __future__ import annotations

import math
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
from tests.conftest import REPO  # noqa: E402

ARMS = ("right", "left")
FRICTION = ("elbow_flexion_friction", "forearm_pronation_friction", "wrist_rps_friction",
            "rail1_translation_static_friction", "rail2_translation_static_friction",
            "rail3_translation_static_friction")  # fmt: skip


@pytest.fixture(scope="session")
def osim_builds(tmp_path_factory):
    root = tmp_path_factory.mktemp("physics_builds")
    return {arm: build(arm, out=root / arm, formats=("osim",)).out_dir for arm in ARMS}


@pytest.fixture(scope="session")
def drops(osim_builds):
    """arm -> a 1 s passive drop from neutral at the recommended settings."""
    return {arm: simulate(osim_builds[arm] / "meii_exo.osim", 1.0) for arm in ARMS}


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
        limit = 1e-3 if name.startswith("rail") else math.radians(1.0)
        assert value <= limit, (name, value)
    # The wrist does fall onto a rail's stop (rail 1 reaches its upper limit).
    assert sim.coordinate("rail1_translation").max() > model.coordinate("rail1_translation").upper
    assert sim.loop_gap.max() < LOOP_TOLERANCE
    assert np.all(np.diff(sim.energy) < 1e-6)  # passive: friction and stops only dissipate


def test_the_drop_loses_energy_exactly_as_its_friction_and_stops_say(osim_builds):
    """E(0) - E(t) equals the work of Table 2's friction (the model's law, the wrist rows as
    the file carries them) and of the stops' damping, integrated along the trajectory: no
    force in the file does work the model does not give it."""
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
            p += float(stop.damping_force(q[k], u[k])) * u[k]
        power.append(p)
    power = np.array(power)
    work = np.sum((power[1:] + power[:-1]) / 2 * np.diff(sim.time))
    lost = sim.energy[-1] - sim.energy[0]
    assert sim.coordinate("rail1_translation").max() > physics.hard_stops(model)[2].upper
    assert lost < 0 and work == pytest.approx(lost, rel=1e-2)  # trapezoid rule at 0.5 ms


def test_the_stops_alone_hold_the_joints(osim_builds):
    """Friction off: the fall is faster, and the stops still stop it near the limits."""
    model = build_model("right")
    sim = simulate(osim_builds["right"] / "meii_exo.osim", 1.0, disabled=FRICTION)
    over = _excursion(model, sim)
    elbow = sim.coordinate("elbow_flexion")
    assert elbow.max() > model.coordinate("elbow_flexion").upper  # it reached the stop
    assert over["elbow_flexion"] < math.radians(0.2)
    assert max(over[r] for r in physics.RAILS) < 3e-3
    # resting on the stop: the end is within the static deflection of K = 20000
    assert abs(elbow[-1] - model.coordinate("elbow_flexion").upper) < math.radians(0.1)


def _friction_power(path, q, u, only):
    """Power (W) of the named forces as OpenSim applies them (validation's own probe)."""
    from meii_model.engines.opensim_engine import load
    from meii_model.validate.checks.friction import opensim_power

    return opensim_power(load(path), q, u, sorted(only))


@pytest.mark.parametrize("arm", ARMS)
def test_osim_friction_is_table2(osim_builds, arm):
    """Elbow and forearm rows exactly; the wrist rows' viscous part exactly about alpha and
    beta (the BushingForce), at a tilted wrist moving on all three rails."""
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
    u[5], u[7] = 0.7, -0.013  # the forearm inside its tanh transition
    u[8:17] = serial_rates(qp[None], qp_dot[None])[0]
    rows = {row.variable: row for row in model.friction}
    for force, name in (("elbow_flexion_friction", "elbow_flexion"),
                        ("forearm_pronation_friction", "forearm_pronation")):  # fmt: skip
        speed = u[[c.name for c in model.coordinates].index(name)]
        want = float(rows[name].torque(speed)) * speed
        assert _friction_power(path, q, u, {force}) == pytest.approx(want, rel=1e-12)
    alpha_dot, beta_dot = qp_dot[6], qp_dot[7]
    want = -(rows["alpha"].viscous * alpha_dot**2 + rows["beta"].viscous * beta_dot**2)
    assert _friction_power(path, q, u, {"wrist_rps_friction"}) == pytest.approx(want, rel=1e-12)


def test_rail_equivalent_is_exact_for_one_rail_alone():
    """At the neutral pose, one rail moving alone: the per-rail law equals Table 2's wrist
    rows about alpha and beta (through the velocity map)."""
    model = build_model("right")
    jac = physics.wrist_jacobian(model)
    rows = physics.rps_friction(model)
    for i, rail in enumerate(physics.rail_friction(model)):
        for v in (-0.05, -0.001, 0.0004, 0.02):
            rates = jac[:, i] * v
            exact = sum(float(row.torque(r)) * j for row, r, j in zip(rows, rates, jac[:, i],
                                                                     strict=True))  # fmt: skip
            assert float(rail.force(v)) == pytest.approx(exact, rel=1e-12, abs=1e-15)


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
        assert np.max(np.abs(state.getQErr().to_numpy())) < 1e-12
        assert np.max(np.abs(state.getUErr().to_numpy())) < 1e-12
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


def test_example_script_simulates_a_build(osim_builds):
    script = REPO / "examples" / "simulate_opensim.py"
    result = subprocess.run(
        [sys.executable, str(script), str(osim_builds["right"]), "--duration", "0.1"],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "loop gap" in result.stdout


def test_motion_command_writes_the_states_and_the_setup(osim_builds, tmp_path):
    from click.testing import CliRunner

    from meii_model_cli.main import cli

    mot, states = tmp_path / "trial.mot", tmp_path / "states.sto"
    result = CliRunner().invoke(cli, [
        "motion", str(REPO / "examples" / "trial_encoders.csv"), "--model",
        str(osim_builds["left"]), "-o", str(mot), "--states", str(states)])  # fmt: skip
    assert result.exit_code == 0, result.output
    labels, values = opensim_analysis.read_table(states)
    assert len(labels) == 37 and values.shape == (200, 37)
    assert labels[0] == "/jointset/cart/cart_rotation/value"
    assert (tmp_path / "trial_analyze.xml").is_file()
    assert (tmp_path / "trial_analysis.osim").is_file()
