"""Tamper tests: one change in a copy of a clean build makes validation fail and name it.

Each change is made with lxml (parse, change one attribute or text, write back). With the
manifest's hashes updated to match, the content checks must catch it (the hash check
passes); without, the hash check catches it too.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
from click.testing import CliRunner

from meii_model.params import MASS_PROPERTIES
from meii_model.validate import CHECKS, validate_build
from meii_model.writers import manifest as manifest_writer
from meii_model.writers import urdf as urdf_writer
from meii_model_cli.main import cli

from .tamper import copy_build, edit_xml, negate, rehash, rename, replace_text, retag, shift

HASH_CHECK = "file hashes (SHA-256) vs manifest.json"

#: Every check but the passive drop: a tampered file is caught by what reads its content
#: (an edit gives the drop new bytes, so it would run again for each case; the drop has its
#: own tests, tests/validate/checks/test_drop.py).
CONTENT_CHECKS = tuple(name for name in CHECKS if name != "drop")


@dataclass(frozen=True)
class Tamper:
    file: str
    xpath: str
    change: object
    element: str  # what a failure must name besides the file
    reported_file: str = ""  # the file named in the failure, when not ``file``
    arm: str = "right"  # the build it changes a copy of

    @property
    def named_file(self) -> str:
        return self.reported_file or self.file


def _add_inertial(link) -> None:
    """Frame 12 is massless (errata 16; the URDF's stand-in 1e-9 kg): give it 10 g."""
    inertial = link.find("inertial")
    inertial.find("mass").set("value", "0.01")
    inertia = inertial.find("inertia")
    for key in ("ixx", "iyy", "izz"):
        inertia.set(key, "1e-6")


def _printed_inertia(frame: str):
    """The inertia of Section 4 as printed (about the frame origin, SolidWorks' product sign)
    in place of the COM tensor: the file as built before docs/errata.md item 18."""
    printed = MASS_PROPERTIES[frame].printed_inertia

    def change(inertia) -> None:
        for key in urdf_writer.INERTIA_KEYS:  # "ixy": row x, column y
            i, j = ("xyz".index(axis) for axis in key[1:])
            inertia.set(key, repr(float(printed[i, j])))

    return change


TAMPERS = {
    "urdf joint origin +0.1 mm": Tamper(
        "meii_exo.urdf", "joint[@name='elbow_flexion']/origin", shift("xyz", 0, 1e-4),
        "elbow_flexion",
    ),
    "osim inertia entry": Tamper(
        "meii_exo.osim", "//Body[@name='forearm']/inertia", shift(None, 4, 1e-6), "forearm",
    ),
    "osim PointConstraint location (rail 3)": Tamper(
        "meii_exo.osim", "//PointConstraint[@name='rail3_ring_closure']/location_body_2",
        shift(None, 1, 1e-4), "rail3_ring_closure",
    ),
    "urdf printed inertia (wrist base)": Tamper(
        "meii_exo.urdf", "link[@name='wrist_base']/inertial/inertia", _printed_inertia("5"),
        "wrist_base",
    ),
    "urdf mass": Tamper(
        "meii_exo.urdf", "link[@name='wrist_ring']/inertial/mass", shift("value", 0, 1e-3),
        "wrist_ring",
    ),
    "osim mass": Tamper(
        "meii_exo.osim", "//Body[@name='rail3']/mass", shift(None, 0, 1e-8), "rail3",
    ),
    "osim coordinate renamed": Tamper(
        "meii_exo.osim", "//Coordinate[@name='elbow_flexion']", rename("elbow_flex"),
        "elbow_flexion",
    ),
    "urdf joint renamed": Tamper(
        "meii_exo.urdf", "joint[@name='forearm_pronation']", rename("forearm_rotation"),
        "forearm_pronation",
    ),
    "xacro property": Tamper(
        "meii_exo.urdf.xacro", "xacro:property[@name='rail_mass']", shift("value", 0, 1e-3),
        "rail1",
    ),
    "urdf joint limit": Tamper(
        "meii_exo.urdf", "joint[@name='rail2_translation']/limit", shift("upper", 0, 1e-6),
        "rail2_translation",
    ),
    "osim misspelled element": Tamper(
        "meii_exo.osim", "//Coordinate[@name='rail1_translation']/clamped", retag("clampd"),
        "clampd",
    ),
    "urdf link given mass": Tamper(
        "meii_exo.urdf", "link[@name='bearing_housing1']", _add_inertial, "bearing_housing1",
    ),
    "srdf group_state value": Tamper(
        "meii_exo.srdf", "group_state/joint[@name='slider1_rotation']", shift("value", 0, 1e-6),
        "slider1_rotation",
    ),
    # The left arm: the mirror-sign paths (z and the rotations about x change sign).
    "left xacro mirrored property sign": Tamper(  # the right arm's slider COM in a left build
        "meii_exo.urdf.xacro", "xacro:property[@name='slider_com']",
        replace_text("value", "${-0.0086891*s}", "${0.0086891*s}"), "slider1", arm="left",
    ),
    "left urdf joint origin z +0.1 mm": Tamper(
        "meii_exo.urdf", "joint[@name='slider2_rotation']/origin", shift("xyz", 2, 1e-4),
        "slider2_rotation", arm="left",
    ),
    # Friction: an engine-level change the text checks do not read (the wrist body's weld
    # frame on the ring turned about the ring's z axis: the body, at the RPS variables,
    # leaves its weld open, so Table 2's wrist rows would act about other axes; OpenSim's
    # constraint errors see it), and a URDF rail's share.
    "osim wrist friction frame turned": Tamper(
        "meii_exo.osim",
        "//WeldConstraint/frames/PhysicalOffsetFrame[@name='wrist_ring_centre']/orientation",
        shift(None, 2, 0.3), "wrist_rps_weld",
    ),
    "left urdf rail damping": Tamper(
        "meii_exo.urdf", "joint[@name='rail3_translation']/dynamics", shift("damping", 0, 0.01),
        "rail3_translation", arm="left",
    ),
    "left osim orientation sign": Tamper(  # the right arm's rotation about x
        "meii_exo.osim",
        "//CustomJoint[@name='slider1_rotation']/frames/PhysicalOffsetFrame/orientation",
        negate(None, 0), "slider1_rotation", arm="left",
    ),
}  # fmt: skip


def _tampered(builds, tmp_path, tamper: Tamper, update_manifest: bool):
    copy = copy_build(builds[tamper.arm], tmp_path / "build")
    edit_xml(copy / tamper.file, tamper.xpath, tamper.change)
    if update_manifest:
        rehash(copy)
    return copy


def _names_it(report, tamper: Tamper) -> bool:
    return any(
        tamper.named_file in f.file and tamper.element in f.text()
        for c in report.checks if c.name != HASH_CHECK for f in c.failures
    )  # fmt: skip


@pytest.mark.parametrize("name", list(TAMPERS))
def test_content_checks_catch_it_with_the_hashes_updated(builds, tmp_path, name):
    tamper = TAMPERS[name]
    report = validate_build(_tampered(builds, tmp_path, tamper, True), samples=4,
                            checks=CONTENT_CHECKS)
    assert not report.passed
    assert report.check(HASH_CHECK).passed  # the hashes match: the content checks caught it
    assert _names_it(report, tamper), "\n".join(report.failure_lines(50))


@pytest.mark.parametrize("name", ["urdf joint origin +0.1 mm", "osim mass", "xacro property"])
def test_the_hash_check_catches_it_without_the_manifest(builds, tmp_path, name):
    tamper = TAMPERS[name]
    report = validate_build(_tampered(builds, tmp_path, tamper, False), samples=4,
                            checks=CONTENT_CHECKS)
    failures = report.check(HASH_CHECK).failures
    assert [f.file for f in failures] == [tamper.file]


def test_an_edit_that_changes_nothing_fails_only_the_hash_check(builds, tmp_path):
    copy = copy_build(builds["right"], tmp_path / "build")
    with open(copy / "meii_exo.srdf", "a", encoding="utf-8") as fh:
        fh.write("<!-- edited by hand -->\n")
    report = validate_build(copy, samples=4, checks=CONTENT_CHECKS)
    assert [c.name for c in report.checks if not c.passed] == [HASH_CHECK]


def test_the_cli_exits_1_and_names_the_change(builds, tmp_path):
    tamper = TAMPERS["osim PointConstraint location (rail 3)"]
    copy = _tampered(builds, tmp_path, tamper, True)
    result = CliRunner().invoke(cli, ["validate", str(copy), "--samples", "4"])
    assert result.exit_code == 1, result.output
    assert "FAIL" in result.stdout and "rail3_ring_closure" in result.stdout
    assert "meii-model: error: validation of" in result.stderr
    assert "rail2_ring_closure open" not in result.stdout  # the other closure is intact


@pytest.mark.parametrize("name", ["left xacro mirrored property sign",
                                  "left urdf joint origin z +0.1 mm", "left osim orientation sign",
                                  "urdf mass", "osim coordinate renamed"])  # fmt: skip
def test_the_cli_exits_1_naming_the_file_and_element(builds, tmp_path, name):
    tamper = TAMPERS[name]
    copy = _tampered(builds, tmp_path, tamper, True)
    result = CliRunner().invoke(cli, ["validate", str(copy), "--samples", "4", "--no-progress"])
    assert result.exit_code == 1, result.output
    assert "FAILED: " in result.stdout and "PASSED" not in result.stdout
    failures = result.stdout.split("\nfailures:\n", 1)[1].splitlines()
    assert any(tamper.named_file in line and tamper.element in line for line in failures), (
        result.stdout
    )
    assert result.stderr.startswith(f"meii-model: error: validation of {copy} failed")
    data = json.loads((copy / "validation.json").read_text(encoding="utf-8"))
    assert data["passed"] is False and data["arm"] == tamper.arm


def test_the_pose_failure_points_at_the_first_wrong_frame(builds, tmp_path):
    report = validate_build(
        _tampered(builds, tmp_path, TAMPERS["urdf joint origin +0.1 mm"], True), samples=4
    )
    first = next(c for c in report.checks if c.group == "poses" and not c.passed).failures[0]
    assert first.element == "frame 4" and "elbow_flexion" in first.message
    assert first.configuration is not None and len(first.q) == 18
    # Frames before the changed joint are unaffected.
    check = report.check("poses position: reference ~ urdf/pinocchio")
    assert check.details["frames"]["3"]["worst"] < 1e-12
    assert check.details["frames"]["4"]["worst"] == pytest.approx(1e-4, rel=1e-6)


def _dynamics_failures(report) -> dict[str, list]:
    return {c.name: list(c.failures) for c in report.checks
            if c.group == "dynamics" and not c.passed}  # fmt: skip


@pytest.mark.parametrize("arm", ["right", "left"])
def test_a_rotated_urdf_inertial_fails_the_dynamics_naming_the_urdf(builds, tmp_path, arm):
    """The forearm's <inertial><origin rpy> turned by 0.3 rad, its numbers untouched and the
    hashes updated: the URDF's M(q) differs from the model's and OpenSim's, in the rows of the
    joints that turn the forearm (q1, q5, q6); its g(q) does not (the COM did not move)."""
    copy = copy_build(builds[arm], tmp_path / "build")
    edit_xml(copy / "meii_exo.urdf", "link[@name='forearm']/inertial/origin",
             shift("rpy", 0, 0.3))  # fmt: skip
    rehash(copy)
    report = validate_build(copy, samples=4, checks=CONTENT_CHECKS)
    assert report.check(HASH_CHECK).passed
    failed = _dynamics_failures(report)
    expected = {f"dynamics M(q): {a} ~ {b}" for a, b in (
        ("reference", "urdf/pinocchio"), ("reference", "urdf/mujoco"),
        ("urdf/pinocchio", "osim/opensim"), ("urdf/mujoco", "osim/opensim"),
        ("urdf/pinocchio", "mjcf/mujoco"), ("urdf/mujoco", "mjcf/mujoco"))}  # fmt: skip
    if arm == "left":
        expected |= {f"dynamics mirror M(q): urdf/{e} = right arm" for e in ("pinocchio", "mujoco")}
    assert set(failed) == expected  # the .osim agrees with the model; no g(q) row fails
    failure = failed["dynamics M(q): urdf/pinocchio ~ osim/opensim"][0]
    assert failure.file == "meii_exo.urdf, meii_exo.osim"
    # the worst entry lies in the rows of the joints that turn the forearm (q1, q5, q6)
    turning = {"cart_rotation", "shoulder_abduction", "elbow_flexion"}
    assert failure.element.startswith("M[")
    assert set(failure.element[2:-1].split(", ")) <= turning, failure.element
    assert "meii_exo.urdf [pinocchio] vs meii_exo.osim [opensim]" in failure.message
    assert "rows that differ: q1, q5-q6" in failure.message
    assert failure.configuration is not None and len(failure.q) == 18
    assert report.check("dynamics M(q): urdf/pinocchio ~ osim/opensim").worst > 1e-5


def test_a_moved_osim_mass_center_fails_the_dynamics_naming_the_osim(builds, tmp_path):
    """The forearm's mass_center 1 mm along y (the mass check sees the number too): M and g
    of OpenSim differ from the model's and the URDF's; the URDF still agrees with the model."""
    copy = copy_build(builds["right"], tmp_path / "build")
    edit_xml(copy / "meii_exo.osim", "//Body[@name='forearm']/mass_center", shift(None, 1, 1e-3))
    rehash(copy)
    report = validate_build(copy, samples=4, checks=CONTENT_CHECKS)
    failed = _dynamics_failures(report)
    assert set(failed) == {f"dynamics {m}(q): {a} ~ osim/opensim" for m in "Mg"
                           for a in ("reference", "urdf/pinocchio", "urdf/mujoco")} | {
        f"dynamics {m}(q): osim/opensim ~ mjcf/mujoco" for m in "Mg"}  # fmt: skip
    failure = failed["dynamics g(q): reference ~ osim/opensim"][0]
    assert failure.file == "meii_exo.osim" and failure.element == "g[shoulder_abduction]"
    assert "rows that differ: q5-q6" in failure.message


def test_a_wrong_osim_gravity_is_named_in_the_gravity_failures(builds, tmp_path):
    copy = copy_build(builds["right"], tmp_path / "build")
    edit_xml(copy / "meii_exo.osim", "Model/gravity", shift(None, 1, 0.00335))  # -9.8033
    rehash(copy)
    report = validate_build(copy, samples=2, checks=CONTENT_CHECKS)
    failed = _dynamics_failures(report)
    assert set(failed) == {f"dynamics g(q): {a} ~ osim/opensim"
                           for a in ("reference", "urdf/pinocchio", "urdf/mujoco")} | {
        "dynamics g(q): osim/opensim ~ mjcf/mujoco"}  # fmt: skip
    assert all("the .osim's gravity is [0.0, -9.8033" in f.message
               for failures in failed.values() for f in failures)  # fmt: skip


def test_an_edited_manifest_is_caught_against_the_model(builds, tmp_path):
    """The manifest carries no hash of itself: its content is checked against the model."""
    copy = copy_build(builds["right"], tmp_path / "build")
    path = copy / "manifest.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    entry = next(c for c in data["coordinates"] if c["name"] == "elbow_flexion")
    entry["range"][1] += 0.01
    path.write_bytes(manifest_writer.to_bytes(data))
    report = validate_build(copy, samples=4, checks=CONTENT_CHECKS)
    failures = report.check("coordinates & names: manifest.json").failures
    assert len(failures) == 1 and "elbow_flexion" in failures[0].message
    assert failures[0].file == "manifest.json"


@pytest.mark.parametrize("key", ["alpha5_prime", "alpha13_double_prime"])
def test_a_tampered_derived_table5_value_in_the_manifest_is_caught(builds, tmp_path, key):
    """The derived Table 5 angles (base -+ 2 pi / 3) are checked like the printed ones."""
    copy = copy_build(builds["right"], tmp_path / "build")
    path = copy / "manifest.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    data["parameters"]["table5"][key]["value"] += 1e-6
    path.write_bytes(manifest_writer.to_bytes(data))
    report = validate_build(copy, samples=2, checks=CONTENT_CHECKS)
    failures = report.check("coordinates & names: manifest.json").failures
    assert [f.element for f in failures] == [f"parameter {key}"]
    assert "2 pi / 3" in failures[0].message and failures[0].file == "manifest.json"
    assert [c.name for c in report.checks if not c.passed] == [
        "coordinates & names: manifest.json"
    ]


def test_an_unknown_subject_key_in_the_manifest_is_a_load_failure(builds, tmp_path):
    """The model is rebuilt from the manifest (model_from_manifest): a key that is no subject
    setting is named, not passed on to SubjectSettings nor dropped."""
    copy = copy_build(builds["right"], tmp_path / "build")
    path = copy / "manifest.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    data["subject"]["knee"] = 0.0
    path.write_bytes(manifest_writer.to_bytes(data))
    report = validate_build(copy, samples=2, checks=CONTENT_CHECKS)
    failures = report.check("load: every file in every engine").failures
    assert [f.file for f in failures] == ["manifest.json"]
    assert "unknown key 'knee'" in failures[0].message


def test_a_reprint_that_reloads_differently_fails_the_round_trip_naming_the_osim(
    builds, tmp_path, monkeypatch
):
    """The round trip loads OpenSim's reprint again: a reprint whose default pose moved (here
    the elbow's default, changed in the reprint only, so the values compared by path still
    agree) is a failure of the round-trip row naming the .osim and the bodies."""
    pytest.importorskip("opensim")
    from meii_model.engines import opensim_engine

    reload = opensim_engine.reload_differences

    def reload_edited(reprinted, *args, **kwargs):
        edit_xml(Path(reprinted), "//Coordinate[@name='elbow_flexion']/default_value",
                 shift(None, 0, 1e-3))  # fmt: skip
        return reload(reprinted, *args, **kwargs)

    copy = copy_build(builds["right"], tmp_path / "build")
    monkeypatch.setattr(opensim_engine, "reload_differences", reload_edited)
    report = validate_build(copy, samples=2, checks=CONTENT_CHECKS)
    check = report.check("load: meii_exo.osim round trip (printToXML, reload)")
    assert not check.passed
    assert all(f.file == "meii_exo.osim" for f in check.failures)
    elements = [f.element for f in check.failures]
    assert "reprint body forearm" in elements and "reprint body upper_arm" not in elements
    assert check.failures[0].message.startswith("meii_exo.osim: reprint body ")
    assert [c.name for c in report.checks if not c.passed] == [check.name]  # nothing else
