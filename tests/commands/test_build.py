"""``meii_model.commands.build.build`` and the manifest (meii_model/writers/manifest.py).

- Atomic: a writer failing midway (after a partial file), a bad user mesh, a failing manifest,
  an interrupt or a failing final rename leave no output folder and no stray files, and with
  ``force`` the previous build stays as it was.
- Reproducible: two builds with the same inputs give byte-identical files, every file.
- The manifest lists every file with its SHA-256 (a tampered file is caught), records the
  model's coordinates, frames, closures, the paper's parameters and the subject, and its
  xacro arguments expand the build's xacro file into the build's URDF.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from meii_model import __version__
from meii_model.commands.build import build
from meii_model.errors import InputError
from meii_model.files import output_folder
from meii_model.kinematics.serial import COORDINATE_NAMES, FRAMES
from meii_model.params import ACTUATED, MASS_PROPERTIES
from meii_model.robot.model import MIRROR, build_model
from meii_model.robot.subject import SubjectSettings, load_subject
from meii_model.writers import ALL_FORMATS, FORMATS, WriteOptions, parse_formats
from meii_model.writers import manifest as manifest_writer

FORMAT_FILES = {"urdf": "meii_exo.urdf", "xacro": "meii_exo.urdf.xacro",
                "srdf": "meii_exo.srdf", "osim": "meii_exo.osim",
                "mjcf": "meii_exo.xml"}  # fmt: skip

#: Table 5 as printed (m, rad).
TABLE5 = {
    "a0": 0.5, "a1": 0.0604774, "a2": 0.13335, "a3": 0.0762, "a4": 0.159385, "a5": 0.0268986,
    "a6": 0.027282, "R": 0.1044956, "r": 0.052881745, "alpha5": 0.094516665,
    "alpha12": 20 * math.pi / 180, "alpha13": 5 * math.pi / 180, "a7": 0.018086622,
    "a8": 0.049692586, "a9": 0.0381, "a10": 0.062809158, "a41": 0.1143, "a42": 0.24837205,
}  # fmt: skip


def tree(folder: Path) -> dict[str, bytes]:
    """Relative path -> bytes of every file under ``folder``."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture(scope="module")
def builds(default_builds) -> dict:
    """Both arms built with the default settings (the session's builds, never modified)."""
    return default_builds


# --------------------------------------------------------------------------------------
# What a build holds.


@pytest.mark.parametrize("arm", ["right", "left"])
def test_build_writes_every_format_meshes_and_the_manifest(builds, arm):
    result = builds[arm]
    model = build_model(arm)
    expected = {*FORMAT_FILES.values(), "manifest.json"}
    for body in model.bodies:
        expected.update(f"meshes/{name}" for name in (body.mesh, body.collision_mesh) if name)
    assert set(tree(result.out_dir)) == expected
    assert [p.relative_to(result.out_dir).as_posix() for p in result.files] == sorted(expected)
    assert entries(result.out_dir.parent) == ["left", "right"]  # no temporary folders left
    assert result.manifest == json.loads((result.out_dir / "manifest.json").read_text())
    mode = stat.S_IMODE(result.out_dir.stat().st_mode)
    umask = os.umask(0o022)
    os.umask(umask)
    assert mode == 0o777 & ~umask  # an ordinary folder, not mkdtemp's private 0o700


@pytest.mark.slow
def test_a_build_in_another_process_gives_byte_identical_files(builds, tmp_path):
    """Another process, another hash seed, output path and working directory: the same bytes,
    every file (nothing depends on set or dict order, the time or the path)."""
    import subprocess
    import sys

    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    code = (
        "from meii_model.commands.build import build; "
        "build('right', out='elsewhere/deeper/right')"
    )
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True)
    first = tree(builds["right"].out_dir)
    second = tree(tmp_path / "elsewhere" / "deeper" / "right")
    assert sorted(first) == sorted(second)
    for name, data in first.items():
        assert second[name] == data, f"{name} differs between two builds"


def test_left_and_right_builds_differ_where_they_should(builds):
    right, left = tree(builds["right"].out_dir), tree(builds["left"].out_dir)
    for name in FORMAT_FILES.values():
        assert right[name] != left[name], name


def test_subset_of_formats_writes_only_those(tmp_path):
    result = build("left", out=tmp_path / "srdf_only", formats="srdf")
    assert set(tree(result.out_dir)) == {"meii_exo.srdf", "manifest.json"}
    assert set(result.manifest["files"]) == {"srdf"}
    result = build("right", out=tmp_path / "osim", formats=["osim"])
    names = set(tree(result.out_dir))
    assert "meii_exo.osim" in names and "meii_exo.urdf" not in names
    assert any(name.startswith("meshes/") for name in names)


def test_parse_formats():
    assert parse_formats("osim, urdf") == ("urdf", "osim")
    assert parse_formats(["srdf", "srdf"]) == ("srdf",)
    assert parse_formats(",".join(ALL_FORMATS)) == ALL_FORMATS
    with pytest.raises(InputError, match="unknown format 'sdf'; allowed: urdf, xacro, srdf"):
        parse_formats("urdf,sdf")
    with pytest.raises(InputError, match="empty"):
        parse_formats(" , ")


def test_package_mesh_uri(tmp_path):
    options = WriteOptions(mesh_uri="package", package_name="my_exo")
    result = build("right", out=tmp_path / "pkg", formats="urdf", options=options)
    urdf = (result.out_dir / "meii_exo.urdf").read_text()
    assert 'filename="package://my_exo/meshes/right/forearm.stl"' in urdf
    assert result.manifest["xacro_args"]["mesh_prefix"] == "package://my_exo/meshes/right"
    assert (result.out_dir / "meshes" / "right" / "forearm.stl").is_file()
    left = build("left", out=tmp_path / "pkg_left", formats="urdf", options=options)
    assert 'filename="package://my_exo/meshes/left/forearm.stl"' in (
        left.out_dir / "meii_exo.urdf").read_text()
    # Both arms' files in one package: no mesh path is shared.
    paths = [{e["path"] for e in r.manifest["files"].values() if e["path"].startswith("meshes")}
             for r in (result, left)]  # fmt: skip
    assert paths[0] and not paths[0] & paths[1]


def test_user_meshes_are_used(builds, tmp_path):
    user = tmp_path / "cad"
    shutil.copytree(builds["right"].out_dir / "meshes", user)
    (user / "forearm_collision.stl").unlink()
    import trimesh

    mesh = trimesh.load_mesh(user / "forearm.stl")
    mesh.apply_scale(1.01)
    mesh.export(user / "forearm.stl")
    result = build("right", out=tmp_path / "cad_build", formats="urdf", mesh_dir=user)
    built = result.out_dir / "meshes"
    assert (built / "forearm.stl").read_bytes() == (user / "forearm.stl").read_bytes()
    assert (built / "forearm_collision.stl").is_file()  # made from the user's mesh
    sha = result.manifest["files"]["mesh:forearm.stl"]["sha256"]
    assert sha == manifest_writer.file_sha256(user / "forearm.stl")


# --------------------------------------------------------------------------------------
# Refusing to overwrite, and replacing with force.


def test_existing_folder_is_refused_without_force(builds):
    target = builds["right"].out_dir
    before = tree(target)
    with pytest.raises(InputError, match="already exists; pass --force"):
        build("right", out=target)
    assert tree(target) == before


def test_force_replaces_a_previous_build_entirely(tmp_path):
    target = tmp_path / "right"
    build("right", out=target, formats="srdf")
    (target / "validation.json").write_text("{}")  # what validate writes into a build
    result = build("right", out=target, formats="urdf,srdf", force=True)
    names = set(tree(target))
    assert "validation.json" not in names and "meii_exo.urdf" in names
    assert set(result.manifest["files"]) >= {"urdf", "srdf"}
    assert entries(tmp_path) == ["right"]


def test_force_keeps_a_build_that_holds_a_file_it_did_not_write(tmp_path):
    target = tmp_path / "right"
    build("right", out=target, formats="srdf")
    (target / "notes.txt").write_text("the user's")
    before = tree(target)
    with pytest.raises(InputError, match=r"does not list \(notes\.txt\)"):
        build("right", out=target, formats="urdf,srdf", force=True)
    assert tree(target) == before and entries(tmp_path) == ["right"]


def test_force_does_not_replace_a_folder_that_is_not_a_build(tmp_path):
    target = tmp_path / "thesis"
    target.mkdir()
    (target / "chapter1.tex").write_text("precious")
    with pytest.raises(InputError, match="not a meii-model build"):
        build("right", out=target, formats="srdf", force=True)
    assert tree(target) == {"chapter1.tex": b"precious"}
    empty = tmp_path / "empty"
    empty.mkdir()
    build("right", out=empty, formats="srdf", force=True)
    assert (empty / "manifest.json").is_file()


def test_a_file_in_the_way_is_refused(tmp_path):
    target = tmp_path / "right"
    target.write_text("a file")
    for force in (False, True):
        with pytest.raises(InputError, match="is not a folder"):
            build("right", out=target, formats="srdf", force=force)
    assert target.read_text() == "a file"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"arm": "both"}, "--arm 'both': allowed values are right, left"),
        ({"formats": "stl"}, "unknown format 'stl'"),
        ({"options": WriteOptions(mesh_uri="http")}, "--mesh-uri 'http'"),
        ({"options": WriteOptions(package_name="My Exo")}, "--package-name 'My Exo'"),
        ({"mesh_dir": "no/such/folder"}, "--mesh-dir no/such/folder: not found"),
        ({"subject_path": "no_such.toml"}, "--config no_such.toml: no such file"),
    ],
)
def test_bad_arguments_are_rejected_before_anything_is_written(tmp_path, kwargs, match):
    kwargs = {"arm": "right", **kwargs}
    with pytest.raises(InputError, match=match):
        build(out=tmp_path / "new" / "right", **kwargs)
    assert entries(tmp_path) == []


# --------------------------------------------------------------------------------------
# Atomic: failures leave nothing behind.


def _partial_then(exc: BaseException, name: str):
    def write(model, out_dir, options=None):
        (Path(out_dir) / name).write_bytes(b"<?xml version='1.0'?>\n<Open")  # a partial file
        raise exc

    return write


@pytest.mark.parametrize("fmt", ["urdf", "osim"])
def test_a_writer_failing_midway_leaves_nothing(tmp_path, monkeypatch, fmt):
    module = FORMATS[fmt]
    monkeypatch.setattr(module, "write", _partial_then(RuntimeError("disk full"), "partial"))
    with pytest.raises(RuntimeError, match="disk full"):
        build("right", out=tmp_path / "a" / "b" / "right")
    assert entries(tmp_path) == []  # neither the output, nor the temporary folder, nor a/b


def test_an_interrupt_leaves_nothing(tmp_path, monkeypatch):
    module = FORMATS["srdf"]
    monkeypatch.setattr(module, "write", _partial_then(KeyboardInterrupt(), "meii_exo.srdf"))
    with pytest.raises(KeyboardInterrupt):
        build("left", out=tmp_path / "left")
    assert entries(tmp_path) == []


def test_a_bad_user_mesh_leaves_nothing(builds, tmp_path):
    """The mesh writer runs after the format writers: its InputError must clean up too."""
    user = tmp_path / "cad"
    shutil.copytree(builds["right"].out_dir / "meshes", user)
    (user / "handle.stl").write_bytes(b"solid nothing\nendsolid nothing\n")
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(InputError, match="handle"):
        build("right", out=out / "right", mesh_dir=user)
    assert entries(out) == []


def test_a_failing_manifest_leaves_the_previous_build_untouched(builds, tmp_path, monkeypatch):
    target = tmp_path / "right"
    shutil.copytree(builds["right"].out_dir, target)
    before = tree(target)

    def failing(model, out_dir, options=None, files=None):
        (Path(out_dir) / "manifest.json").write_text('{"arm": ')
        raise OSError("no space left on device")

    monkeypatch.setattr(manifest_writer, "write", failing)
    with pytest.raises(InputError, match="cannot write the build .no space"):
        build("right", out=target, force=True)
    assert tree(target) == before
    assert entries(tmp_path) == ["right"]


def test_a_failing_final_rename_restores_the_previous_build(builds, tmp_path, monkeypatch):
    target = tmp_path / "right"
    shutil.copytree(builds["right"].out_dir, target)
    (target / "validation.json").write_text("the previous build")
    before = tree(target)
    real_rename = output_folder._rename_noreplace

    def rename(src, dst):
        if Path(dst) == target and Path(src).name.startswith(".right.meii-tmp-"):
            raise OSError(18, "Invalid cross-device link")
        return real_rename(src, dst)

    monkeypatch.setattr(output_folder, "_rename_noreplace", rename)
    with pytest.raises(InputError, match="cross-device"):
        build("right", out=target, force=True, formats="srdf")
    assert tree(target) == before
    assert entries(tmp_path) == ["right"]


# --------------------------------------------------------------------------------------
# The manifest.


def _hash_failures(folder: Path) -> list[str]:
    """The roles whose file fails validation's hash check (validate/checks/hashes.py)."""
    from meii_model.validate.checks import hashes
    from meii_model.validate.context import Context

    ctx = Context(Path(folder), manifest_writer.read_manifest(folder), np.zeros((0, 18)))
    [result] = hashes.run(ctx)
    return sorted(failure.element for failure in result.failures)


def test_a_format_file_keeps_its_role_under_any_name_the_writer_gives_it(monkeypatch):
    """The role of a file is looked up from the registry: the writer's FILENAME, not a name
    written down elsewhere."""
    from meii_model import writers

    monkeypatch.setitem(writers.FORMAT_FILES, "renamed.urdf", "urdf")
    assert manifest_writer.file_role("renamed.urdf") == "urdf"
    assert manifest_writer.file_role("meshes/forearm.stl") == "mesh:forearm.stl"
    assert manifest_writer.file_role("notes.txt") == "notes.txt"


@pytest.mark.parametrize("arm", ["right", "left"])
def test_manifest_hashes_every_file_and_catches_tampering(builds, tmp_path, arm):
    out = builds[arm].out_dir
    data = manifest_writer.read_manifest(out)
    on_disk = {name for name in tree(out) if name != "manifest.json"}
    assert {entry["path"] for entry in data["files"].values()} == on_disk
    for role, entry in data["files"].items():
        assert entry["sha256"] == manifest_writer.file_sha256(out / entry["path"]), role
        if entry["path"].startswith("meshes/"):
            assert role == "mesh:" + entry["path"].removeprefix("meshes/")
        else:
            assert FORMAT_FILES[role] == entry["path"]
    assert _hash_failures(out) == []

    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    urdf = copy / "meii_exo.urdf"
    urdf.write_bytes(urdf.read_bytes().replace(b"0.13335", b"0.13336", 1))
    (copy / "meshes" / "handle.stl").unlink()
    assert _hash_failures(copy) == ["mesh:handle.stl", "urdf"]


@pytest.mark.parametrize("arm", ["right", "left"])
def test_manifest_header_and_json_form(builds, arm):
    out = builds[arm].out_dir
    raw = (out / "manifest.json").read_bytes()
    data = json.loads(raw)
    assert raw == (json.dumps(data, sort_keys=True, indent=2) + "\n").encode()
    assert b"NaN" not in raw and b"Infinity" not in raw
    assert (data["arm"], data["tool"], data["version"]) == (arm, "meii-model", __version__)
    assert data["mirror_plane_normal"] == [0.0, 0.0, 1.0]
    assert data["robot_name"] == f"meii_exo_{arm}"

    def walk(value, key=None):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, k)
        elif isinstance(value, list):
            for v in value:
                walk(v, key)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            # Only the coordinate index q and the MJCF addresses are integers; every quantity
            # is a JSON float.
            assert isinstance(value, float) or key in ("q", "mjcf_qpos_address",
                                                       "mjcf_dof_address"), (key, value)

    walk(data)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_manifest_coordinates_are_the_model_s(builds, arm):
    model = build_model(arm)
    coords = builds[arm].manifest["coordinates"]
    assert [c["q"] for c in coords] == list(range(1, 19))
    assert [c["name"] for c in coords] == list(COORDINATE_NAMES)
    roles = [c["role"] for c in coords]
    assert (roles.count("passive"), roles.count("actuated"), roles.count("dependent")) == (7, 5, 6)
    for entry, spec in zip(coords, model.coordinates, strict=True):
        assert entry["type"] == spec.kind and entry["unit"] == (
            "m" if spec.kind == "prismatic" else "rad")  # fmt: skip
        assert entry["range"] == [spec.lower, spec.upper]
        assert entry["default"] == spec.default
        assert entry["locked"] is (spec.role == "passive")
        assert entry["urdf_joint"] == entry["osim_coordinate"] == spec.name
        assert (entry["effort"], entry["velocity"], entry["damping"], entry["friction"]) == (
            spec.effort, spec.velocity, spec.damping, spec.friction)  # fmt: skip
        if spec.name in ACTUATED:  # hardware facts
            limit = ACTUATED[spec.name]
            assert entry["range"] == [limit.lower, limit.upper]
            assert (entry["effort"], entry["velocity"]) == (limit.effort, limit.velocity)
    np.testing.assert_array_equal([c["default"] for c in coords], model.default_q)
    by_name = {c["name"]: c for c in coords}
    assert (by_name["elbow_flexion"]["damping"], by_name["elbow_flexion"]["friction"]) == (
        0.1215, 0.9491)  # Table 2  # fmt: skip
    assert (by_name["forearm_pronation"]["damping"],
            by_name["forearm_pronation"]["friction"]) == (0.0167, 0.139)  # fmt: skip


@pytest.mark.parametrize("arm", ["right", "left"])
def test_manifest_frames_and_closures(builds, arm):
    model = build_model(arm)
    data = builds[arm].manifest
    assert set(data["frames"]) == {f.id.replace("'", "p") for f in FRAMES}
    assert "4p" in data["frames"] and data["frames"]["4p"]["table7"] == "4'"
    assert data["frames"]["0"]["urdf_link"] == "world"
    assert data["frames"]["0"]["osim_body"] == "ground"
    for frame in FRAMES[1:]:
        entry = data["frames"][frame.id.replace("'", "p")]
        assert entry["urdf_link"] == entry["osim_body"] == model.frame_bodies[frame.id]
    urdf = etree.parse(str(builds[arm].out_dir / "meii_exo.urdf")).getroot()
    links = {link.get("name") for link in urdf.iter("link")}
    assert {e["urdf_link"] for e in data["frames"].values()} <= links
    assert len(data["closures"]) == len(model.closures) == 2
    for entry, closure in zip(data["closures"], model.closures, strict=True):
        assert entry["name"] == entry["osim_constraint"] == closure.name
        assert entry["urdf_links"] == [closure.frame_1, closure.frame_2]
        assert set(entry["urdf_links"]) <= links
        assert entry["bodies"] == [closure.body_1, closure.body_2]
        np.testing.assert_array_equal(entry["points"][0], closure.point_1)
        np.testing.assert_array_equal(entry["points"][1], closure.point_2)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_manifest_parameters_are_the_paper_s(builds, arm):
    params = builds[arm].manifest["parameters"]
    table5 = params["table5"]
    for name, value in TABLE5.items():
        assert table5[name]["value"] == value, name
        assert table5[name]["unit"] == ("rad" if name.startswith("alpha") else "m")
        assert table5[name]["source"].startswith("paper Table 5")
    assert table5["a56"]["value"] == TABLE5["a5"] - TABLE5["a6"]
    assert table5["alpha5_prime"]["value"] == TABLE5["alpha5"] - 2 * math.pi / 3
    assert table5["alpha13_double_prime"]["value"] == TABLE5["alpha13"] + 2 * math.pi / 3
    mass = params["mass_properties"]
    assert set(mass) == {frame.replace("'", "p") for frame in MASS_PROPERTIES}
    for frame, props in MASS_PROPERTIES.items():
        entry = mass[frame.replace("'", "p")]
        sign = MIRROR if arm == "left" else np.eye(3)
        assert entry["mass"] == props.mass
        np.testing.assert_array_equal(entry["com"], sign @ np.array(props.com) + 0.0)
        np.testing.assert_array_equal(entry["inertia"], sign @ props.com_inertia @ sign + 0.0)
        assert entry["source"].startswith(f"paper Section 4, frame {frame}")
    assert mass["3"]["mass"] == 3.42222721 and mass["14"]["com"][1] == 0.06844240


def test_manifest_records_the_subject_in_si(tmp_path):
    config = tmp_path / "subject.toml"
    config.write_text(
        "[passive]\nshoulder_abduction_deg = 30\ncounterweight_m = 0.05\n"
        "[neutral]\nelbow_flexion_deg = -45\nwrist_flexion_deg = 10\nxc_m = 0.095\n",
        encoding="utf-8",
    )
    result = build("left", subject_path=config, out=tmp_path / "left", formats="srdf")
    subject = result.manifest["subject"]
    assert subject == {key: float(value) for key, value in load_subject(config).as_dict().items()}
    assert subject["shoulder_abduction"] == math.radians(30.0)
    assert subject["elbow_flexion"] == math.radians(-45.0) and subject["xc"] == 0.095
    by_name = {c["name"]: c for c in result.manifest["coordinates"]}
    assert by_name["shoulder_abduction"]["default"] == math.radians(30.0)
    assert by_name["counterweight"]["default"] == 0.05
    default = build_model("right").default_q
    assert by_name["rail1_translation"]["default"] != default[11]  # the wrist moved


def test_manifest_of_the_default_subject_resolves_xc():
    model = build_model("right", SubjectSettings())
    data = manifest_writer.manifest_dict(model, Path("."), files=[])
    assert data["subject"]["xc"] == pytest.approx(0.10833, abs=1e-5)


def _same_xml(a: etree._Element, b: etree._Element, path: str = "") -> None:
    """Same elements, attributes and text; numbers equal to 1e-12; comments ignored."""
    where = f"{path}/{a.tag}[{a.get('name', '')}]"
    assert a.tag == b.tag, where
    assert sorted(a.attrib) == sorted(b.attrib), where
    for key, value in a.attrib.items():
        tokens_a, tokens_b = value.split(), b.get(key).split()
        assert len(tokens_a) == len(tokens_b), (where, key)
        for ta, tb in zip(tokens_a, tokens_b, strict=True):
            try:
                assert abs(float(ta) - float(tb)) <= 1e-12, (where, key, ta, tb)
            except ValueError:
                assert ta == tb, (where, key)
    assert (a.text or "").strip() == (b.text or "").strip(), where

    # URDF gives no meaning to the order of links and joints (xacro's macro groups them).
    def key(child):
        return (child.tag, child.get("name", ""))

    kids_a = sorted((c for c in a if isinstance(c.tag, str)), key=key)
    kids_b = sorted((c for c in b if isinstance(c.tag, str)), key=key)
    assert [c.tag for c in kids_a] == [c.tag for c in kids_b], where
    for ca, cb in zip(kids_a, kids_b, strict=True):
        _same_xml(ca, cb, where)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_xacro_args_expand_the_build_s_xacro_into_its_urdf(builds, tmp_path, arm):
    from meii_model.engines import xacro_engine
    config = tmp_path / "subject.toml"
    config.write_text("[passive]\ncart_x_m = 0.25\nhandle_position_m = -0.01\n", encoding="utf-8")
    options = WriteOptions(mesh_uri="package", package_name="meii_exo_description")
    for result in (
        builds[arm],
        build(arm, subject_path=config, out=tmp_path / arm, formats="urdf,xacro", options=options),
    ):
        args = result.manifest["xacro_args"]
        assert args["arm"] == arm
        expanded = xacro_engine.expand(result.out_dir / "meii_exo.urdf.xacro", args)
        urdf = etree.parse(str(result.out_dir / "meii_exo.urdf")).getroot()
        _same_xml(etree.fromstring(expanded), urdf)


def test_read_manifest_errors(tmp_path, builds):
    with pytest.raises(InputError, match="not found or not a folder"):
        manifest_writer.read_manifest(tmp_path / "nowhere")
    with pytest.raises(InputError, match="no manifest"):
        manifest_writer.read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        manifest_writer.read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("[1, 2]")
    with pytest.raises(InputError, match="expected a JSON object, got list"):
        manifest_writer.read_manifest(tmp_path)
    data = dict(builds["right"].manifest)
    del data["coordinates"]
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="missing keys coordinates"):
        manifest_writer.read_manifest(tmp_path)
    data = {**builds["right"].manifest, "tool": "other"}
    (tmp_path / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="tool = 'other'"):
        manifest_writer.read_manifest(tmp_path)


def test_an_unwritable_parent_is_a_one_line_input_error(tmp_path, monkeypatch):
    def mkdtemp(**kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(output_folder.tempfile, "mkdtemp", mkdtemp)
    with pytest.raises(InputError, match=r"cannot write into .*sub \(Permission denied\)"):
        build("right", out=tmp_path / "sub" / "right", formats="srdf")
    assert entries(tmp_path) == []  # the parent it created is gone again
