"""``meii-model dynamics``: a recording to a .sto of actuator forces, one pose, bad input."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner

from meii_model.commands.inverse_dynamics import force_column
from meii_model.commands.motion.derivatives import differentiate, window_samples
from meii_model.dynamics import ACTUATED_COORDINATES, Dynamics
from meii_model_cli.main import cli
from tests.conftest import REPO

TRIAL = REPO / "examples" / "trial_encoders.csv"


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _read_sto(path):
    from meii_model.engines.opensim_engine import opensim_module

    table = opensim_module().TimeSeriesTable(str(path))
    labels = list(table.getColumnLabels())
    data = np.array([[table.getDependentColumn(c).to_numpy()] for c in labels])[:, 0].T
    return np.array(table.getIndependentColumn()), labels, data


def test_recording_forces_are_the_inverse_dynamics_of_the_differentiated_recording(
        build_dir, models, tmp_path):  # fmt: skip
    """The .sto opens in OpenSim's TimeSeriesTable with InverseDynamicsTool's column
    names, and holds M u'' + C u' + G - Q_f of the Savitzky-Golay derivatives."""
    out = tmp_path / "forces.sto"
    result = run("dynamics", TRIAL, "--model", build_dir, "-o", out)
    assert result.exit_code == 0, result.output
    time, labels, data = _read_sto(out)
    assert labels == [force_column(n) for n in ACTUATED_COORDINATES]
    assert labels[0] == "elbow_flexion_moment" and labels[2] == "rail1_translation_force"
    raw = np.loadtxt(TRIAL, delimiter=",", skiprows=1)
    u = raw[:, 1:6].copy()
    u[:, :2] = np.radians(u[:, :2])
    du, ddu = differentiate(raw[:, 0], u, window_samples(raw[:, 0], 0.05))
    expected = Dynamics(models["right"]).inverse(u, du, ddu)
    assert np.allclose(time, raw[:, 0])
    assert np.max(np.abs(data - expected)) < 1e-9


def test_anatomical_recording_gives_the_same_forces_as_its_encoders(build_dir, models,
                                                                    tmp_path):  # fmt: skip
    """The same smooth motion given as encoders and as anatomical coordinates: the forces
    agree to the differentiator's accuracy (it sees different, equally smooth signals)."""
    dyn = Dynamics(models["right"])
    t = np.linspace(0.0, 1.0, 1001)
    x = np.column_stack([-0.8 + 0.3 * np.sin(2 * t), 0.2 * np.cos(3 * t), 0.2 * np.sin(4 * t),
                         -0.1 * np.sin(3 * t), 0.09 + 0.01 * np.sin(2 * t)])  # fmt: skip
    u = dyn.state(x, "anatomical").u
    header = "time,elbow_rad,forearm_rad,"
    anatomical, encoders = tmp_path / "a.csv", tmp_path / "e.csv"
    np.savetxt(anatomical, np.column_stack([t, x]), delimiter=",", comments="", fmt="%.17g",
               header=header + "alpha_rad,beta_rad,xc_m")  # fmt: skip
    np.savetxt(encoders, np.column_stack([t, u]), delimiter=",", comments="", fmt="%.17g",
               header=header + "l1_m,l2_m,l3_m")  # fmt: skip
    for csv in (anatomical, encoders):
        result = run("dynamics", csv, "--model", build_dir, "--no-friction", "--window", "0.02")
        assert result.exit_code == 0, result.output
    _, _, from_anatomical = _read_sto(anatomical.with_suffix(".sto"))
    _, _, from_encoders = _read_sto(encoders.with_suffix(".sto"))
    inner = slice(50, -50)  # away from the ends, where the fits are one-sided
    scale = np.max(np.abs(from_encoders))
    assert np.max(np.abs(from_anatomical[inner] - from_encoders[inner])) < 1e-5 * scale


def test_pose_prints_mass_matrix_gravity_and_inertias(build_dir, models):
    result = run("dynamics", "--pose", "elbow=-45,forearm=30,alpha=10,beta=0,xc=0.095",
                 "--model", build_dir, "--json")  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    dyn = Dynamics(models["right"])
    u = np.array([report["pose"]["actuated"][n] for n in ACTUATED_COORDINATES])
    assert np.allclose(report["actuated"]["mass_matrix"], dyn.mass_matrix(u)[0], rtol=1e-12)
    assert np.allclose(report["actuated"]["gravity_compensation"],
                       dyn.gravity_compensation(u)[0], rtol=1e-12)  # fmt: skip
    x = [np.radians(-45), np.radians(30), np.radians(10), 0.0, 0.095]
    assert np.allclose(list(report["pose"]["anatomical"].values()), x, atol=1e-12)
    inertia = np.diagonal(dyn.mass_matrix(x, "anatomical")[0])
    assert np.allclose(report["anatomical"]["effective_inertia"], inertia, rtol=1e-12)
    rest = dyn.constraint_forces(u, np.zeros(5), np.zeros(5))
    loops = report["holding_loads"]["loop_forces"]
    assert np.allclose([loops[name] for name in rest.closure_names], rest.closure[0],
                       rtol=1e-12)  # fmt: skip
    assert list(report["holding_loads"]["locked_coordinates"]) == list(rest.passive_names)
    text = run("dynamics", "--pose", "elbow=-45", "--model", build_dir)
    assert text.exit_code == 0 and "effective inertia" in text.output
    assert "rail2_ring_closure force at rest" in text.output


def _one_line(result, *fragments):
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meii-model: error: "), result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_bad_rows_are_named_and_skipped(build_dir, tmp_path):
    rows = TRIAL.read_text().splitlines()
    rows[5] = "0.04,-42.49,1.25,nan,0.11,0.115"  # data row 5, line 6
    rows[9] = "0.08,-40,2,0.2,0.11,0.115"  # a rail far out of travel: row 9, line 10
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(rows) + "\n")
    out = tmp_path / "bad.sto"
    _one_line(run("dynamics", bad, "--model", build_dir, "-o", out), "row 5 (line 6)",
              "2 bad rows", "--skip-bad")  # fmt: skip
    assert not out.exists()
    result = run("dynamics", bad, "--model", build_dir, "-o", out, "--skip-bad")
    assert result.exit_code == 0, result.output
    assert "row 5 (line 6)" in result.stderr and "row 9 (line 10)" in result.stderr
    time, _, data = _read_sto(out)
    assert len(time) == len(rows) - 3 and np.all(np.isfinite(data))


def test_bad_input_is_one_line(build_dir, tmp_path):
    _one_line(run("dynamics", "--model", build_dir), "INPUT.csv", "--pose")
    _one_line(run("dynamics", TRIAL, "--model", build_dir, "--pose", "elbow=1"), "not both")
    _one_line(run("dynamics", "--model", build_dir, "--pose", "knee=3"), "knee")
    _one_line(run("dynamics", "--model", tmp_path, "--pose", "elbow=-10"), "--model")
    _one_line(run("dynamics", TRIAL, "--model", build_dir, "--window", "-1",
                  "-o", tmp_path / "x.sto"), "window")  # fmt: skip
    copy = tmp_path / "trial.csv"
    copy.write_bytes(TRIAL.read_bytes())
    _one_line(run("dynamics", copy, "--model", build_dir, "-o", copy), "-o")
    assert copy.read_bytes() == TRIAL.read_bytes()  # the input is never replaced


def test_a_pose_value_that_rounds_to_zero_prints_without_a_minus_sign(build_dir):
    """beta = 0 comes back from the wrist solve as a round-off (-1e-17 rad or so)."""
    import re

    result = run("dynamics", "--pose", "elbow=-45,forearm=30,alpha=10,beta=0,xc=0.095",
                 "--model", build_dir)  # fmt: skip
    assert result.exit_code == 0, result.output
    assert re.search(r"^  beta +0\.0000 deg ", result.output, re.MULTILINE), result.output
    assert not re.search(r"-0\.0+(?![0-9])(?:e[+-]\d+)?\b", result.output), result.output
