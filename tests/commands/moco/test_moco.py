"""``meii-model moco``: the exo's forces by Moco against ``meii-model dynamics``, the
assistance study on the built-in arm, and every refusal.

Coarse meshes and short slices of examples/trial_encoders.csv keep the solves to a few
seconds (the full recording and the full assistance study: benchmarks/bench_moco.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from meii_model_cli.main import cli
from tests.conftest import REPO

TRIAL = REPO / "examples" / "trial_encoders.csv"
#: The exo study's slice (s) and mesh interval (s): 10 intervals.
EXO_SLICE, EXO_MESH = 0.40, 0.04
#: Coarse-mesh agreement with meii-model dynamics (RMS over the interior, relative). The
#: full recording at the default 0.02 s mesh agrees to 0.1% (docs/moco.md); this slice at a
#: 0.04 s mesh was measured at 0.02% (q6, q8) and 0.4% (rails, per-rail friction).
COARSE_AGREEMENT = 0.02
#: The assistance study's slice and mesh: 3 intervals. The embedded arm is coupled at the
#: subject's neutral xc (0.1083 m), where the exo reaches the trial's wrist for 0.19 s.
ASSIST_SLICE, ASSIST_MESH = 0.15, 0.05


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def slice_of(path: Path, seconds: float, out: Path, time_scale: float = 1.0) -> Path:
    """The rows of ``path`` up to ``seconds``, their times multiplied by ``time_scale``."""
    lines = path.read_text().splitlines()
    rows = [lines[0]]
    for line in lines[1:]:
        fields = line.split(",")
        if float(fields[0]) <= seconds + 1e-9:
            rows.append(",".join([repr(float(fields[0]) * time_scale), *fields[1:]]))
    out.write_text("\n".join(rows) + "\n")
    return out


def read_sto(path: Path):
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    header = dict(line.split("=", 1) for line in lines[:end] if "=" in line)
    data = np.array([[float(v) for v in line.split("\t")] for line in lines[end + 2:]])
    return header, lines[end + 1].split("\t"), data


def one_line(result, code: int, *fragments) -> str:
    assert result.exit_code == code, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meii-model: error: "), result.stderr
    assert "Traceback" not in result.output
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def exo_study(moco_build, tmp_path_factory):
    root = tmp_path_factory.mktemp("moco_exo")
    recording = slice_of(TRIAL, EXO_SLICE, root / "slice.csv")
    result = run("moco", recording, "--model", moco_build, "-o", root / "out",
                 "--mesh-interval", EXO_MESH)  # fmt: skip
    assert result.exit_code == 0, result.output
    dynamics = run("dynamics", recording, "--model", moco_build, "-o", root / "dynamics.sto")
    assert dynamics.exit_code == 0, dynamics.output
    return root, json.loads((root / "out" / "moco.json").read_text())


def test_forces_are_in_the_layout_of_meii_model_dynamics(exo_study):
    root, _ = exo_study
    header, columns, data = read_sto(root / "out" / "forces.sto")
    their_header, their_columns, _ = read_sto(root / "dynamics.sto")
    assert columns == their_columns == ["time", "elbow_flexion_moment", "forearm_pronation_moment",
                                        "rail1_translation_force", "rail2_translation_force",
                                        "rail3_translation_force"]  # fmt: skip
    for key in ("units", "inDegrees", "model", "arm", "source", "input"):
        assert header[key] == their_header[key], key
    assert header["generator"].endswith(" moco") and "MocoInverse" in header["solver"]
    assert np.isclose(data[0, 0], 0.0) and np.isclose(data[-1, 0], EXO_SLICE)


def test_the_forces_agree_with_meii_model_dynamics(exo_study):
    """Two routes to one answer, measured here from the files (interior: 0.1 s in from each
    end): every motor against meii-model dynamics, Table 2's friction exactly on both sides
    (the Moco model's wrist body carries the wrist rows)."""
    root, report = exo_study
    _, _, exact = read_sto(root / "dynamics.sto")
    _, _, moco = read_sto(root / "out" / "forces.sto")
    inside = (exact[:, 0] >= 0.1 - 1e-9) & (exact[:, 0] <= EXO_SLICE - 0.1 + 1e-9)
    shared = np.isclose(exact[:, 0][:, None], moco[:, 0][None, :], rtol=0, atol=1e-9)
    inside &= shared.any(axis=1)  # the instants both computed (every other sample)
    ours = moco[shared.argmax(axis=1)[inside], 1:]
    assert inside.sum() == 11
    for k in range(5):
        reference = exact[inside, 1 + k]
        rms = np.sqrt(np.mean((ours[:, k] - reference) ** 2) / np.mean(reference**2))
        assert rms < COARSE_AGREEMENT, (k, rms)
    assert report["wrist_friction"] == "exact" and "agreement_table2" not in report
    assert max(report["agreement"]["rms_relative"].values()) < COARSE_AGREEMENT


def test_the_report_names_the_solve_and_the_limits(exo_study):
    root, report = exo_study
    assert report["success"] and report["status"] == "Solve_Succeeded"
    assert report["solver"]["solver"] == "MocoCasADiSolver"
    assert report["mesh"] == {"interval_s": EXO_MESH, "intervals": 10, "points": 21}
    assert report["wall_time_s"] > 0 and report["objective"] > 0
    loops = report["constraint_error"]["by_constraint"]
    assert set(loops) == {"rail2_ring_closure", "rail3_ring_closure", "wrist_rps_weld"}
    assert max(v["m"] for v in loops.values()) < 1e-6
    limits = report["limits"]
    assert set(limits) == {f"{c}_actuator" for c in ("elbow_flexion", "forearm_pronation",
                           "rail1_translation", "rail2_translation", "rail3_translation")}
    assert all(0 < v["peak_fraction"] < 1 and not v["binds"] for v in limits.values())
    assert sorted(report["files"]) == sorted(p.name for p in (root / "out").iterdir())
    assert (root / "out" / "forces.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_solution_is_moco_s_own(exo_study):
    import opensim

    root, _ = exo_study
    solution = opensim.MocoTrajectory(str(root / "out" / "solution.sto"))
    assert solution.getNumControls() == 5 and solution.getNumTimes() == 21
    _, _, forces = read_sto(root / "out" / "forces.sto")
    elbow = solution.getControlMat("/forceset/elbow_flexion_actuator").ravel()
    assert np.allclose(elbow * 10.0, forces[:, 1], atol=1e-9)  # controls x effort limit


# --------------------------------------------------------------------------------------
# Refusals: one line, the exit code, no OUT.


def test_a_build_without_the_moco_model_is_refused(default_builds, tmp_path):
    out = tmp_path / "out"
    one_line(run("moco", TRIAL, "--model", default_builds["right"].out_dir, "-o", out), 2,
             "holds no Moco model (meii_exo_moco.osim)", "--formats ...,moco")  # fmt: skip
    assert not out.exists()


def test_a_folder_that_is_no_build_is_refused(tmp_path):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "out"
    one_line(run("moco", TRIAL, "--model", tmp_path / "empty", "-o", out), 2,
             "neither a build folder", "nor a coupled folder")  # fmt: skip
    one_line(run("moco", TRIAL, "--model", tmp_path / "missing", "-o", out), 2, "not a folder")
    assert not out.exists()


def test_a_recording_the_motors_cannot_follow_names_the_motor_and_the_time(moco_build, tmp_path):
    fast = slice_of(TRIAL, 1.0, tmp_path / "fast.csv", time_scale=0.125)  # 64 x the torques
    out = tmp_path / "out"
    line = one_line(run("moco", fast, "--model", moco_build, "-o", out), 1,
                    "the motors cannot follow", "elbow_flexion_actuator needs",
                    "beyond its limit of 10 N m")  # fmt: skip
    assert " at t = " in line and not out.exists()


def test_a_solver_failure_gives_moco_s_reason(moco_build, tmp_path):
    recording = slice_of(TRIAL, 0.08, tmp_path / "short.csv")
    out = tmp_path / "out"
    one_line(run("moco", recording, "--model", moco_build, "-o", out, "--mesh-interval", 0.04,
                 "--max-iterations", 1), 1, "Moco did not solve",
             "Maximum_Iterations_Exceeded")  # fmt: skip
    assert not out.exists()


def test_bad_rows_are_refused_as_motion_refuses_them(moco_build, tmp_path):
    lines = TRIAL.read_text().splitlines()
    lines[5] = lines[5].replace("0.04,", "0.02,", 1)  # time goes back
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    one_line(run("moco", bad, "--model", moco_build, "-o", tmp_path / "out"), 2,
             "row 5 (line 6)", "time must increase", "--skip-bad")  # fmt: skip
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------------------
# The assistance study, on the built-in arm.


@pytest.fixture(scope="module")
def assistance(tmp_path_factory, coupled_embedded):
    root = tmp_path_factory.mktemp("moco_assist")
    recording = slice_of(TRIAL, ASSIST_SLICE, root / "slice.csv")
    result = run("moco", recording, "--model", coupled_embedded["right"].out_dir, "-o",
                 root / "out", "--mesh-interval", ASSIST_MESH)  # fmt: skip
    assert result.exit_code == 0, result.output
    return root, json.loads((root / "out" / "moco.json").read_text())


def test_assistance_lowers_the_persons_effort_within_the_motors_limits(assistance):
    """The embedded arm, right side: with the motors assisting, the person's effort falls
    below a tenth of what it is when the person carries the passive exo (measured 99% less
    over the first second, docs/moco.md)."""
    root, report = assistance
    assert report["study"] == "assistance"
    assert all(s["success"] for s in report["solves"].values())
    assert report["human_effort_active_exo"] < 0.1 * report["human_effort_passive_exo"]
    assert 0 < report["exo_peak_force_fraction"] <= 1
    assert report["objective_weights"]["exo_controls"] == 0.01
    assert report["coupled"]["cuffs"]["upper_arm"].startswith("left out")
    for solve in ("passive", "active"):
        cuffs = report["solves"][solve]["cuff_forces"]
        assert set(cuffs) == {"forearm", "handle"}
        assert all(np.isfinite(v["peak_force_n"]) for v in cuffs.values())
    passive = report["solves"]["passive"]["human_torque_rms_nm"]
    active = report["solves"]["active"]["human_torque_rms_nm"]
    assert active["elbow_flex_r"] < passive["elbow_flex_r"]
    # the person's reserves are on the person's joints only: the exo's wrist body is the exo's
    assert set(passive) == set(active) == {"elbow_flex_r", "pro_sup_r", "wrist_flex_r",
                                            "wrist_dev_r"}  # fmt: skip
    assert (root / "out" / "human_torques.png").is_file()
    assert report["frames"] == 16 and report["mesh"]["intervals"] == 3


def test_human_motion_goes_with_a_coupled_folder_only(moco_build, tmp_path):
    mot = tmp_path / "arm.mot"
    mot.write_text("x\n")
    one_line(run("moco", TRIAL, "--model", moco_build, "-o", tmp_path / "out",
                 "--human-motion", mot), 2, "--human-motion goes with a coupled folder")


def test_an_output_it_did_not_write_is_never_replaced(moco_build, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    one_line(run("moco", TRIAL, "--model", moco_build, "-o", out), 2,
             "already exists; pass --force")  # fmt: skip
    one_line(run("moco", TRIAL, "--model", moco_build, "-o", out, "--force"), 2,
             "not a meii-model Moco study")  # fmt: skip
    one_line(run("moco", out / "notes.txt", "--model", moco_build, "-o", out, "--force"), 2,
             "inside the output folder")  # fmt: skip
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_a_human_motion_file_is_read_in_its_units_at_the_recordings_times(tmp_path):
    from meii_model.commands.moco.assistance import read_human_motion
    from meii_model.errors import InputError

    mot = tmp_path / "arm.mot"
    mot.write_text("arm\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nendheader\n"
                   "time\telbow_flex_r\t/jointset/radioulnar_r/pro_sup_r/value\n"
                   "0\t90\t10\n0.5\t100\t20\n1\t110\t30\n")  # fmt: skip
    time = np.array([0.0, 0.25, 1.0])
    values = read_human_motion(mot, time, ["elbow_flex_r", "pro_sup_r", "wrist_flex_r"])
    assert set(values) == {"elbow_flex_r", "pro_sup_r"}
    assert np.allclose(values["elbow_flex_r"], np.radians([90, 95, 110]))
    assert np.allclose(values["pro_sup_r"], np.radians([10, 15, 30]))
    with pytest.raises(InputError, match="covers 0 .. 1 s; the recording 0 .. 2 s"):
        read_human_motion(mot, np.array([0.0, 2.0]), ["elbow_flex_r"])
    with pytest.raises(InputError, match="no column for the person's coordinates wrist_dev_r"):
        read_human_motion(mot, time, ["wrist_dev_r"])


def test_an_output_inside_the_model_folder_is_refused(moco_build):
    """The build a study reads is an input: nothing is written inside it."""
    before = sorted(p.name for p in Path(moco_build).iterdir())
    one_line(run("moco", TRIAL, "--model", moco_build, "-o", Path(moco_build) / "study"), 2,
             "inside the input folder --model")  # fmt: skip
    assert sorted(p.name for p in Path(moco_build).iterdir()) == before
