"""validate_build on clean builds: everything passes, every check ran, the JSON is stable."""

from __future__ import annotations

import io
import json
import sys

import pytest

from meii_model.commands.build import build
from meii_model.errors import InputError
from meii_model.kinematics.serial import FRAMES
from meii_model.validate import tolerances as tol
from meii_model.validate import validate_build

from .conftest import SAMPLES
from .tamper import copy_build

ARMS = ("right", "left")
POSE_SOURCES = ("reference", "urdf/yourdfpy", "urdf/pinocchio", "urdf/mujoco", "xacro/yourdfpy",
                "osim/opensim", "mjcf/mujoco")  # fmt: skip


@pytest.mark.parametrize("arm", ARMS)
def test_a_clean_build_passes(clean_reports, arm):
    report = clean_reports[arm]
    assert report.passed, "\n".join(report.failure_lines())
    assert report.arm == arm and report.configurations.shape == (SAMPLES, 18)


@pytest.mark.parametrize("arm", ARMS)
def test_every_pair_of_sources_is_compared_on_every_frame(clean_reports, arm):
    report = clean_reports[arm]
    poses = [c for c in report.checks if c.group == "poses"]
    pairs = [c for c in poses if "wrist body" not in c.name]
    assert len(pairs) == 2 * 21  # 7 sources, all pairs, position and rotation
    wrist = sorted(c.name for c in poses if "wrist body" in c.name)  # in the two that carry it
    assert wrist == [f"poses {q}: {s} wrist body on the ring centre"
                     for q in ("position", "rotation") for s in ("mjcf/mujoco", "osim/opensim")]
    for check in pairs:
        assert set(check.details["frames"]) == {f.id for f in FRAMES}
        assert check.tolerance in (tol.POSE_POSITION, tol.POSE_ROTATION)
    names = " ".join(c.name for c in pairs)
    for source in POSE_SOURCES:
        assert names.count(source) == 2 * 6


@pytest.mark.parametrize("arm", ARMS)
def test_the_loops_close_exactly_and_the_ring_centre_carries_errata_11(clean_reports, arm):
    """The closure points sit on the bearing triangle, so the loops close to round-off; the
    ring centre is 4.5e-10 m off the RPS solution's: a7, a8 of 12_13T carry 9 digits."""
    report = clean_reports[arm]
    for check in report.checks:
        if check.group == "closures" and "ring centre" not in check.name:
            assert check.worst < 1e-14, check.name
    residue = report.check("closures: reference ring centre vs RPS (errata 11)")
    assert 3e-10 < residue.worst < tol.CLOSURE


def test_only_the_left_build_has_the_mirror_check(clean_reports):
    groups = {arm: {c.group for c in r.checks} for arm, r in clean_reports.items()}
    assert "mirror" in groups["left"] and "mirror" not in groups["right"]
    expected = {"hashes", "load", "poses", "closures", "assembly", "inertia", "dynamics",
                "coordinates"}  # fmt: skip
    assert expected <= groups["right"]


DYNAMICS_SOURCES = ("reference", "urdf/pinocchio", "urdf/mujoco", "osim/opensim", "mjcf/mujoco")


@pytest.mark.parametrize("arm", ARMS)
def test_every_engine_has_the_same_dynamics(clean_reports, arm):
    """M(q) and g(q) in every pair of the 5 sources: round-off apart, but between files that
    carry different stand-in inertials (1e-9 kg each: the URDF on its 11 massless links, the
    MJCF on its 7 moving ones, the .osim none), which show at ~1e-9 of max|M| and max|g|. The
    reference is computed with the stand-ins of the file it is compared with."""
    report = clean_reports[arm]
    pairs = [c for c in report.checks if c.name.startswith(("dynamics M(q): ", "dynamics g(q): "))]
    assert len(pairs) == 2 * 10
    families = {"urdf/pinocchio": "urdf", "urdf/mujoco": "urdf", "osim/opensim": "osim",
                "mjcf/mujoco": "mjcf"}  # fmt: skip
    for check in pairs:
        assert check.passed, "\n".join(f.text() for f in check.failures)
        assert check.details["configurations"] == list(range(min(SAMPLES, tol.DYNAMICS_SAMPLES)))
        a, b = check.name.split(": ", 1)[1].split(" ~ ")
        if a != "reference" and families[a] != families[b]:
            assert check.tolerance == tol.DYNAMICS_MUJOCO
            assert 1e-10 < check.worst < check.tolerance / 5, check.name
        else:
            assert check.tolerance == tol.DYNAMICS
            assert check.worst < 1e-14, check.name
    names = " ".join(c.name for c in pairs)
    for source in DYNAMICS_SOURCES:
        assert names.count(source) == 2 * 4
    validity = report.check("dynamics: M(q) symmetric positive definite (every source)")
    assert validity.passed and set(validity.details) == set(DYNAMICS_SOURCES)
    assert all(d["min_eigenvalue"] > 1e-4 for d in validity.details.values())


def test_the_left_files_have_the_right_arms_dynamics(clean_reports):
    mirrored = [c for c in clean_reports["left"].checks if c.name.startswith("dynamics mirror")]
    assert len(mirrored) == 2 * 4 and all(c.passed for c in mirrored)
    assert not any(c.name.startswith("dynamics mirror") for c in clean_reports["right"].checks)


@pytest.mark.parametrize("arm", ARMS)
def test_the_assembler_ran_on_every_configuration_away_from_a_singularity(clean_reports, arm):
    check = next(c for c in clean_reports[arm].checks if c.group == "assembly")
    checked, skipped = check.details["configurations"], check.details["skipped_near_singularity"]
    assert sorted(checked + skipped) == list(range(SAMPLES))  # below the cap: all but those
    assert len(checked) >= SAMPLES * 3 // 4 and len(check.details["errors"]) == len(checked)
    assert check.name == (
        f"assembly: osim/opensim rails locked ({len(checked)} of {SAMPLES} configurations; "
        f"{len(skipped)} skipped near a singularity)"
    )
    assert check.passed and check.worst <= tol.ASSEMBLY


def test_the_assembler_count_grows_with_n_to_its_cap(builds, tmp_path):
    report = validate_build(builds["right"], samples=150, json_path=tmp_path / "v.json")
    check = next(c for c in report.checks if c.group == "assembly")
    assert len(check.details["configurations"]) == tol.ASSEMBLY_SAMPLES == 100
    skipped = len(check.details["skipped_near_singularity"])
    assert 0 < skipped < 150 - 100
    assert check.name.startswith("assembly: osim/opensim rails locked (100 of 150 configurations; "
                                 f"{skipped} skipped")  # fmt: skip
    assert check.passed and check.worst < 1e-8, "\n".join(f.text() for f in check.failures)


def test_validation_json_is_deterministic_and_complete(builds, tmp_path):
    first = validate_build(builds["right"], samples=5, seed=3, json_path=tmp_path / "a.json")
    second = validate_build(builds["right"], samples=5, seed=3, json_path=tmp_path / "b.json")
    data = (tmp_path / "a.json").read_bytes()
    assert data == (tmp_path / "b.json").read_bytes()
    parsed = json.loads(data)
    assert parsed["samples"] == 5 and parsed["seed"] == 3 and parsed["passed"] is True
    assert len(parsed["configurations"]) == 5 and len(parsed["configurations"][0]) == 18
    assert json.dumps(parsed, sort_keys=True, indent=2) + "\n" == data.decode()
    assert str(builds["right"]) not in data.decode()  # no absolute paths, no timestamps
    assert [c.name for c in first.checks] == [c["name"] for c in parsed["checks"]]
    assert first.to_bytes() == second.to_bytes()


def test_validation_json_goes_into_the_build_by_default(builds, tmp_path):
    copy = copy_build(builds["right"], tmp_path / "b")
    report = validate_build(copy, samples=2)
    assert report.json_path == copy / "validation.json" and report.json_path.is_file()


def test_a_file_that_does_not_load_is_a_failure_naming_it(builds, tmp_path):
    copy = copy_build(builds["right"], tmp_path / "b")
    (copy / "meii_exo.osim").write_text("<OpenSimDocument><Model", encoding="utf-8")
    report = validate_build(copy, samples=3)
    assert not report.passed
    load = report.check("load: every file in every engine")
    assert load.failures and all(f.file == "meii_exo.osim" for f in load.failures)
    assert any("cannot load it" in f.message for f in load.failures)
    # What does not depend on the .osim still ran and passed.
    assert report.check("poses position: reference ~ urdf/pinocchio").passed


def test_a_missing_file_is_a_failure_naming_it(builds, tmp_path):
    copy = copy_build(builds["right"], tmp_path / "b")
    (copy / "meii_exo.urdf").unlink()
    report = validate_build(copy, samples=3)
    texts = [f.text() for f in report.failures]
    assert any("meii_exo.urdf" in t and "missing" in t for t in texts)
    assert not report.check("file hashes (SHA-256) vs manifest.json").passed


def test_a_folder_that_is_not_a_build_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no manifest"):
        validate_build(tmp_path, samples=2)


@pytest.mark.parametrize(("samples", "seed", "key"), [(0, 0, "--samples"), (3, -1, "--seed")])
def test_bad_arguments_are_input_errors(builds, samples, seed, key):
    with pytest.raises(InputError, match=key):
        validate_build(builds["right"], samples=samples, seed=seed)


def test_a_build_of_some_formats_checks_what_it_has(tmp_path):
    out = build("right", out=tmp_path / "urdf_only", formats="urdf").out_dir
    report = validate_build(out, samples=3)
    assert report.passed, "\n".join(report.failure_lines())
    names = " ".join(c.name for c in report.checks)
    assert "urdf/pinocchio" in names and "osim" not in names and "xacro" not in names


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal, as a console's is."""

    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(
    ("terminal", "progress", "drawn"),
    [(True, True, True), (True, False, False), (False, True, False)],
)
def test_the_progress_bar_goes_to_a_terminal_stderr_only(builds, tmp_path, monkeypatch,
                                                         terminal, progress, drawn):  # fmt: skip
    stderr = _Terminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", stderr)
    report = validate_build(builds["right"], samples=2, progress=progress,
                            json_path=tmp_path / "v.json")  # fmt: skip
    assert report.passed
    text = stderr.getvalue()
    if drawn:
        assert "validating  [" in text and "check coordinates" in text  # label, bar, step
        assert "#" in text and "\r" in text  # filled and redrawn in place
    else:
        assert text == ""
