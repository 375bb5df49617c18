"""manifest.json and validation.json follow their shipped JSON Schemas (meii_model/files/schemas/),
carry format_version, stable check ids, the manifest's SHA-256, and one key per frame."""

from __future__ import annotations

import copy
import json

import jsonschema
import pytest

from meii_model.files.resources import SCHEMAS, load_schema
from meii_model.validate import validate_build
from meii_model.validate.report import FORMAT_VERSION as VALIDATION_VERSION
from meii_model.validate.report import check_id
from meii_model.writers.manifest import FORMAT_VERSION as MANIFEST_VERSION
from meii_model.writers.manifest import file_sha256, frame_key

ARMS = ("right", "left")


def _validator(name: str) -> jsonschema.Draft202012Validator:
    schema = load_schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.fixture(scope="module")
def documents(builds, clean_reports) -> dict[tuple[str, str], dict]:
    """(file, arm) -> the parsed manifest.json / validation.json of the session's builds."""
    out = {}
    for arm in ARMS:
        out["manifest.json", arm] = json.loads((builds[arm] / "manifest.json").read_text())
        out["validation.json", arm] = json.loads(clean_reports[arm].json_path.read_text())
    return out


def _keys(value, path=""):
    """Every (path, key) of the dicts in a JSON document."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield path, key
            yield from _keys(item, f"{path}/{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _keys(item, f"{path}/{i}")


@pytest.mark.parametrize("name", sorted(SCHEMAS))
@pytest.mark.parametrize("arm", ARMS)
def test_real_outputs_follow_their_schemas(documents, name, arm):
    _validator(name).validate(documents[name, arm])


def test_each_file_carries_the_format_version_its_schema_describes(documents):
    for (name, _arm), data in documents.items():
        version = MANIFEST_VERSION if name == "manifest.json" else VALIDATION_VERSION
        assert data["format_version"] == version
        pattern = load_schema(name)["properties"]["format_version"]["pattern"]
        assert jsonschema.Draft202012Validator({"pattern": pattern}).is_valid(version)
        assert load_schema(name)["$id"].endswith(":" + version.split(".")[0])


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_the_schemas_refuse_what_is_not_the_layout(documents, name):
    validator = _validator(name)
    good = documents[name, "left"]
    for key in load_schema(name)["required"]:  # every required key is needed
        broken = {k: v for k, v in good.items() if k != key}
        assert not validator.is_valid(broken), key
    for key, bad in (("arm", "middle"), ("format_version", "2.0"), ("format_version", 1)):
        assert not validator.is_valid({**good, key: bad}), (key, bad)
    # A later minor version may add keys: an unknown top-level key is allowed.
    assert validator.is_valid({**good, "up_axis": "y"})


def test_the_manifest_schema_is_strict_on_files_frames_and_coordinates(documents):
    validator = _validator("manifest.json")
    good = documents["manifest.json", "right"]
    cases = []
    for mutate in (
        lambda d: d["files"]["urdf"].update(sha256=d["files"]["urdf"]["sha256"].upper()),
        lambda d: d["files"]["urdf"].update(path="../meii_exo.urdf"),
        lambda d: d["files"]["urdf"].update(size=3),
        lambda d: d["frames"].update({"4'": d["frames"]["4p"]}),
        lambda d: d["coordinates"].pop(),
        lambda d: d["coordinates"][0].update(role="free"),
        lambda d: d["coordinates"][5].update(range=[0.0]),
        lambda d: d["parameters"]["mass_properties"]["4"].update(mass=0.0),
    ):
        data = copy.deepcopy(good)
        mutate(data)
        cases.append(validator.is_valid(data))
    assert cases == [False] * len(cases)


def test_the_manifest_schema_ties_the_wrist_body_to_its_friction_mode(documents):
    """A manifest of this format says where the wrist's friction is; with ``exact`` it has
    the wrist body and its auxiliary coordinates, with ``rails`` neither (motion writes the
    auxiliary columns from them)."""
    validator = _validator("manifest.json")
    good = documents["manifest.json", "right"]
    assert good["wrist_friction"] == "exact" and validator.is_valid(good)
    cases = []
    for mutate in (
        lambda d: d.pop("auxiliary_coordinates"),
        lambda d: d.pop("wrist_body"),
        lambda d: d.pop("wrist_friction"),
        lambda d: d.update(wrist_friction="rails"),
    ):
        data = copy.deepcopy(good)
        mutate(data)
        cases.append(validator.is_valid(data))
    assert cases == [False] * len(cases)
    rails = copy.deepcopy(good)
    for key in ("auxiliary_coordinates", "wrist_body"):
        rails.pop(key)
    rails["wrist_friction"] = "rails"
    assert validator.is_valid(rails)


def test_the_validation_schema_is_strict_on_checks(documents):
    validator = _validator("validation.json")
    good = documents["validation.json", "right"]
    for mutate in (
        lambda d: d["checks"][0].pop("id"),
        lambda d: d["checks"][0].update(id="Poses: A ~ B"),
        lambda d: d["checks"][0].update(passed="yes"),
        lambda d: d.update(manifest_sha256="0" * 63),
        lambda d: d["configurations"][0].pop(),
    ):
        data = copy.deepcopy(good)
        mutate(data)
        assert not validator.is_valid(data)


def test_check_ids_are_unique_and_stable_across_samples_and_seeds(builds, clean_reports, tmp_path):
    for report in clean_reports.values():
        ids = [c.id for c in report.checks]
        assert len(ids) == len(set(ids))
    again = validate_build(builds["right"], samples=4, seed=7, json_path=tmp_path / "v.json")
    first = [c.id for c in clean_reports["right"].checks]
    assert [c.id for c in again.checks] == first
    # The assembly row's name holds its counts; its id does not.
    assembly = [c for c in again.checks if c.group == "assembly"]
    assert assembly and all(c.id == "assembly-osim-opensim-rails-locked" for c in assembly)
    assert [c.name for c in assembly] != [c.name for c in clean_reports["right"].checks
                                          if c.group == "assembly"]  # fmt: skip
    # The same checks have the same ids on both arms; the left adds its mirror relations.
    left = {c.id for c in clean_reports["left"].checks}
    assert set(first) < left and all("mirror" in i for i in left - set(first))


def test_check_id():
    assert check_id("poses position: reference ~ urdf/yourdfpy") == (
        "poses-position-reference-vs-urdf-yourdfpy"
    )
    assert check_id("mass properties: meii_exo.urdf.xacro (expanded)") == (
        "mass-properties-meii-exo-urdf-xacro-expanded"
    )


def test_the_report_is_tied_to_the_manifest_it_checked(builds, documents):
    for arm in ARMS:
        report = documents["validation.json", arm]
        assert report["manifest_sha256"] == file_sha256(builds[arm] / "manifest.json")
    assert (documents["validation.json", "right"]["manifest_sha256"]
            != documents["validation.json", "left"]["manifest_sha256"])  # fmt: skip


def test_one_key_per_frame_in_every_json_file(documents):
    frames = set(documents["manifest.json", "right"]["frames"])
    assert "4p" in frames and frame_key("4'") == "4p"
    for (name, arm), data in documents.items():
        primed = [f"{path}/{key}" for path, key in _keys(data) if "'" in key]
        assert not primed, (name, arm, primed[:3])
    # Frame-keyed details use the manifest's keys (poses: every Table 7 frame).
    report = documents["validation.json", "right"]
    poses = next(c for c in report["checks"] if c["group"] == "poses")
    assert set(poses["details"]["frames"]) == frames
