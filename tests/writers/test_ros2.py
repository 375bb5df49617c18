"""The ROS 2 description package (writers/ros2/package.py) and its joint-state logic
(joint_states.py).

What this machine can check without ROS: package.xml parsed and validated by catkin_pkg,
CMakeLists.txt installing every share folder, the node and its solver, the URDF loaded by
yourdfpy with package:// resolved to the package (every mesh found), the launch file and the
node compiled and their logic run (the launch file against recording stand-ins for
launch/launch_ros and the ament index), the published states keeping the wrist's loops closed
in the package's own URDF, one package name everywhere, and the up axis (REP-103). The node's
solver without meii_model: tests/writers/test_ros2_solver.py.
"""

from __future__ import annotations

import json
import os
import py_compile
import re
import shlex
import shutil
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
import yourdfpy
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model import __version__
from meii_model.commands.build import build
from meii_model.engines import yourdfpy_engine
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.writers import ros2
from meii_model.writers._format import Z_UP_ROTATION
from meii_model.writers.manifest import file_sha256
from meii_model.writers.ros2.joint_states import (
    ACTUATED,
    ANATOMICAL,
    CommandState,
    JointStateSolver,
)
from meii_model_cli.main import cli
from tests.conftest import ALPHA_BETA, REPO, XC

catkin_package = pytest.importorskip("catkin_pkg.package")

#: Loop closure: the two closure frames of a solved state coincide (m); as validation's.
CLOSURE_TOLERANCE = 1e-9
SUBJECT = REPO / "examples" / "subject.toml"


#: Loading a generated package's scripts writes no __pycache__ into it (tests/writers/conftest.py).
pytestmark = pytest.mark.usefixtures("no_bytecode")


def _doc_build_line() -> list[str]:
    """docs/ros.md's build command, as written there (its arguments)."""
    text = (REPO / "docs" / "ros.md").read_text(encoding="utf-8")
    (line,) = [x for x in text.splitlines() if x.startswith("meii-model build ")]
    return shlex.split(line)[1:]


@pytest.fixture(scope="module")
def left(tmp_path_factory) -> Path:
    """A left-arm build with the example subject, made by docs/ros.md's own line in a
    checkout's layout after ``make build``: the ROS 2 package beside the plain URDF, SRDF
    and meshes."""
    checkout = tmp_path_factory.mktemp("checkout")
    (checkout / "examples").mkdir()
    shutil.copy(SUBJECT, checkout / "examples" / "subject.toml")
    (checkout / "build" / "left").mkdir(parents=True)  # make build's
    (checkout / "build" / "left" / "manifest.json").write_text("{}")
    cwd = Path.cwd()
    os.chdir(checkout)
    try:
        result = CliRunner().invoke(cli, _doc_build_line())
    finally:
        os.chdir(cwd)
    assert result.exit_code == 0, result.output
    (out,) = [p for p in (checkout / "build").iterdir() if p.name != "left"]
    return out


@pytest.fixture(scope="module")
def package(left) -> Path:
    return left / "meii_exo_left_description"


def _resolver(package: Path):
    prefix = f"package://{package.name}/"

    def resolve(fname: str) -> str:
        assert fname.startswith(prefix), fname  # no mesh is referred to any other way
        return str(package / fname[len(prefix):])

    return resolve


@pytest.fixture(scope="module")
def package_urdf(package) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(package / "urdf" / "meii_exo.urdf"), load_meshes=True,
                              filename_handler=_resolver(package))  # fmt: skip


def test_package_xml_is_a_valid_format_3_package(package):
    parsed = catkin_package.parse_package(package / "package.xml")
    parsed.validate()
    assert parsed.package_format == 3
    assert parsed.name == package.name == "meii_exo_left_description"
    assert parsed.version == __version__
    assert [d.name for d in parsed.buildtool_depends] == ["ament_cmake"]
    assert parsed.get_build_type() == "ament_cmake"
    runs = {d.name for d in parsed.exec_depends}
    assert {"robot_state_publisher", "rviz2", "rclpy", "sensor_msgs", "launch_ros",
            "ament_index_python", "python3-numpy"} <= runs  # fmt: skip
    assert parsed.licenses == ["BSD-3-Clause"]


def test_cmakelists_installs_every_folder_and_the_node(package):
    text = (package / "CMakeLists.txt").read_text()
    assert re.search(rf"^project\({package.name}\b", text, re.M)
    assert "find_package(ament_cmake REQUIRED)" in text
    assert text.rstrip().endswith("ament_package()")
    installed = re.search(r"install\(DIRECTORY ([^)]*?)\s+DESTINATION share/\$\{PROJECT_NAME\}\)",
                          text).group(1).split()  # fmt: skip
    folders = {p.name for p in package.iterdir() if p.is_dir()}
    assert set(installed) == folders - {"scripts"}
    assert {"urdf", "meshes", "srdf", "launch", "rviz"} <= set(installed)
    programs = re.search(r"install\(PROGRAMS (\S+)\s+DESTINATION lib/\$\{PROJECT_NAME\}\)", text)
    node = package / programs.group(1)
    assert node.is_file() and node.stat().st_mode & 0o111
    # The node loads its solver from beside itself: both go to lib/<package>/.
    beside = re.findall(r"install\((?:PROGRAMS|FILES) (\S+)\s+DESTINATION lib/\$\{PROJECT_NAME\}\)",
                        text)  # fmt: skip
    assert sorted(beside) == sorted(f"scripts/{p.name}" for p in (package / "scripts").iterdir())


def test_the_urdf_loads_with_package_uris_resolved_and_every_mesh(package, package_urdf, left):
    text = (package / "urdf" / "meii_exo.urdf").read_text()
    uris = re.findall(r'filename="([^"]+)"', text)
    assert uris and all(u.startswith(f"package://{package.name}/meshes/") for u in uris)
    visuals = sum(len(link.visuals) for link in package_urdf.robot.links)
    assert len(package_urdf.scene.geometry) == visuals > 0  # every visual mesh was found
    # The same robot as the build's URDF: only the mesh URIs differ.
    plain = (left / "meii_exo.urdf").read_text()
    assert text.replace(f"package://{package.name}/meshes/", "meshes/") == plain
    srdf_file = package / "srdf" / "meii_exo.srdf"
    assert srdf_file.read_bytes() == (left / "meii_exo.srdf").read_bytes()
    for mesh in (left / "meshes").iterdir():
        assert (package / "meshes" / mesh.name).read_bytes() == mesh.read_bytes()
    assert {p.name for p in (package / "meshes").iterdir()} == {
        p.name for p in (left / "meshes").iterdir()
    }


def test_the_manifest_hashes_every_file_of_the_package(left, package):
    files = json.loads((left / "manifest.json").read_text())["files"]
    by_path = {entry["path"]: entry["sha256"] for entry in files.values()}
    inside = sorted(p for p in package.rglob("*") if p.is_file())
    assert len(inside) > 30
    for path in inside:
        assert by_path[path.relative_to(left).as_posix()] == file_sha256(path)


class _Recorder:
    """Stands in for a launch / launch_ros class: remembers its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_launch_modules(monkeypatch, shares: dict[str, Path]):
    """Recording stand-ins for launch and launch_ros, and an ament index that knows the
    packages of ``shares`` (name -> share folder) and no other."""
    modules = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.conditions", "launch.substitutions", "launch_ros",
        "launch_ros.actions", "ament_index_python", "ament_index_python.packages",
    )}  # fmt: skip
    classes = {"launch": ["LaunchDescription"], "launch.actions": ["DeclareLaunchArgument"],
               "launch.conditions": ["IfCondition"],
               "launch.substitutions": ["LaunchConfiguration"],
               "launch_ros.actions": ["Node"]}  # fmt: skip
    for module, names in classes.items():
        for name in names:
            setattr(modules[module], name, type(name, (_Recorder,), {}))

    class PackageNotFoundError(KeyError):
        pass

    def get_package_share_directory(name: str) -> str:
        if name not in shares:
            raise PackageNotFoundError(name)
        return str(shares[name])

    index = modules["ament_index_python.packages"]
    index.get_package_share_directory = get_package_share_directory
    index.PackageNotFoundError = PackageNotFoundError
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)


def _load(path: Path, name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launch(launch_file: Path, shares: dict[str, Path], monkeypatch) -> tuple[dict, dict]:
    """Run the launch file's generate_launch_description: (nodes by package, arguments)."""
    _fake_launch_modules(monkeypatch, shares)
    actions = _load(launch_file, "meii_display_launch").generate_launch_description().args[0]
    nodes = {a.kwargs["package"]: a.kwargs for a in actions if type(a).__name__ == "Node"}
    arguments = {a.args[0]: a.kwargs for a in actions
                 if type(a).__name__ == "DeclareLaunchArgument"}  # fmt: skip
    return nodes, arguments


def test_the_launch_file_starts_the_three_nodes_on_the_package_files(package, monkeypatch,
                                                                     tmp_path):  # fmt: skip
    launch_file = package / "launch" / ros2.LAUNCH
    py_compile.compile(str(launch_file), cfile=str(package.parent / "launch.pyc"), doraise=True)
    # Installed as colcon does with --symlink-install, from a source folder of another name:
    # the launch file (a link into the sources) finds the share folder by the ament index.
    share = tmp_path / "install" / "share" / package.name
    share.mkdir(parents=True)
    for folder in ros2.SHARE_FOLDERS:
        (share / folder).symlink_to(package / folder)
    source = tmp_path / "src" / "exo_sources"
    shutil.copytree(package / "launch", source / "launch")
    nodes, arguments = _launch(source / "launch" / ros2.LAUNCH, {package.name: share},
                               monkeypatch)  # fmt: skip
    # Our node, not joint_state_publisher (which would move the dependent joints on their own).
    assert set(nodes) == {"robot_state_publisher", package.name, "rviz2"}
    urdf_text = nodes["robot_state_publisher"]["parameters"][0]["robot_description"]
    assert urdf_text == (package / "urdf" / "meii_exo.urdf").read_text()
    ours = nodes[package.name]
    assert ours["executable"] == ros2.NODE and (package / "scripts" / ros2.NODE).is_file()
    assert Path(ours["parameters"][0]["config"]) == share / "config" / "joint_states.json"
    rviz = nodes["rviz2"]["arguments"]
    assert rviz[0] == "-d" and Path(rviz[1]) == share / "rviz" / "display.rviz"
    assert Path(rviz[1]).is_file()
    assert arguments["mode"]["choices"] == ["actuated", "anatomical"]
    # The package's name comes from the index lookup, never from a folder's name.
    assert "__file__" not in launch_file.read_text()
    with pytest.raises(KeyError):
        _launch(launch_file, {"exo_sources": share}, monkeypatch)


def test_the_rviz_configuration_shows_the_robot_in_the_world_frame(package, left):
    config = yaml.safe_load((package / "rviz" / "display.rviz").read_text())
    manager = config["Visualization Manager"]
    displays = {d["Class"]: d for d in manager["Displays"]}
    assert displays["rviz_default_plugins/RobotModel"]["Description Topic"] == {
        "Value": "/robot_description"}
    assert manager["Global Options"]["Fixed Frame"] == "world"
    # ROS is z-up (REP-103): a build with the package is z-up, and the grid is its floor.
    assert json.loads((left / "manifest.json").read_text())["up"] == "z"
    assert displays["rviz_default_plugins/Grid"]["Plane"] == "XY"


@pytest.fixture(scope="module")
def node(package):
    path = package / "scripts" / ros2.NODE
    py_compile.compile(str(path), cfile=str(package.parent / "node.pyc"), doraise=True)
    assert "import rclpy" not in path.read_text().split("def main")[0]  # importable without ROS
    module = _load(path, "meii_joint_states_node")
    assert module.SOLVER == ros2.SOLVER  # the file the package holds beside it
    return module


def _closure_gaps(engine, names, positions, closures) -> float:
    """The largest gap (m) between the two frames of a loop closure, at one joint state."""
    assert tuple(names) == COORDINATE_NAMES  # published in q1..q18 order
    poses = engine.link_poses(np.array([positions]))
    return max(float(np.linalg.norm(poses[a][0, :3, 3] - poses[b][0, :3, 3]))
               for a, b in closures)  # fmt: skip


@pytest.fixture(scope="module")
def package_engine(package):
    """The package's URDF in the project's yourdfpy engine (exact below 10 nm)."""
    return yourdfpy_engine.from_bytes((package / "urdf" / "meii_exo.urdf").read_bytes(), package,
                                      meshes=False)  # fmt: skip


@pytest.fixture(scope="module")
def closures(left):
    return [tuple(c["urdf_links"]) for c in json.loads((left / "manifest.json").read_text())
            ["closures"]]  # fmt: skip


def test_the_node_starts_at_the_builds_neutral_pose(node, package, left, package_urdf,
                                                   package_engine, closures):
    state = node.make_state(str(package / "config" / "joint_states.json"), "actuated")
    names, positions = state.joint_state()
    assert set(names) == set(package_urdf.actuated_joint_names) and len(names) == 18
    manifest = json.loads((left / "manifest.json").read_text())
    defaults = {c["urdf_joint"]: c["default"] for c in manifest["coordinates"]}
    np.testing.assert_allclose(positions, [defaults[n] for n in names], atol=1e-9)
    assert any(abs(defaults[c["urdf_joint"]]) > 0 for c in manifest["coordinates"]
               if c["role"] == "passive")  # the example subject's settings, not zeros
    assert _closure_gaps(package_engine, names, positions, closures) < CLOSURE_TOLERANCE


@settings(max_examples=25, deadline=None)
@given(alpha=ALPHA_BETA, beta=ALPHA_BETA, xc=XC, elbow=st.floats(-1.5, 0.0),
       forearm=st.floats(-1.5, 1.5))  # fmt: skip
def test_every_published_state_keeps_the_loops_closed(node, package, package_engine, closures,
                                                     alpha, beta, xc, elbow, forearm):
    config = str(package / "config" / "joint_states.json")
    anatomical = node.make_state(config, "anatomical")
    refused = anatomical.command(list(ANATOMICAL), [elbow, forearm, alpha, beta, xc])
    names, positions = anatomical.joint_state()
    assert _closure_gaps(package_engine, names, positions, closures) < CLOSURE_TOLERANCE
    if refused is not None:  # out of reach or out of range: the neutral pose stays
        assert positions == node.make_state(config, "anatomical").joint_state()[1]
        return
    q = dict(zip(names, positions, strict=True))
    assert (q["elbow_flexion"], q["forearm_pronation"]) == (elbow, forearm)
    # The same pose driven by its rails (forward kinematics) gives the same 18 joints.
    actuated = node.make_state(config, "actuated")
    assert actuated.command(list(ACTUATED), [q[n] for n in ACTUATED]) is None
    np.testing.assert_allclose(actuated.joint_state()[1], positions, atol=1e-9)


def test_a_command_the_wrist_cannot_take_is_refused_and_the_state_stays(node, package):
    state = node.make_state(str(package / "config" / "joint_states.json"), "actuated")
    before = state.joint_state()
    refused = state.command(["rail1_translation"], [0.3])  # beyond the rail's travel
    assert refused is not None and "rail" in refused
    assert state.joint_state() == before
    assert "unknown input 'alpha'" in state.command(["alpha"], [0.1])
    assert "not a finite number" in state.command(["elbow_flexion"], [float("nan")])
    assert "2 names but 1 positions" in state.command(["elbow_flexion", "x"], [0.1])
    assert state.joint_state() == before
    assert state.command(["elbow_flexion"], [-0.5]) is None
    assert dict(zip(*state.joint_state(), strict=True))["elbow_flexion"] == -0.5


def test_the_solver_rejects_a_configuration_that_is_not_table_6(package):
    data = json.loads((package / "config" / "joint_states.json").read_text())
    data["coordinates"][8]["role"] = "actuated"
    with pytest.raises(Exception, match="q9 is actuated revolute; Table 6 has dependent"):
        JointStateSolver.from_config(data)
    del data["coordinates"][0]
    with pytest.raises(Exception, match="expected q1..q18"):
        JointStateSolver.from_config(data)
    with pytest.raises(Exception, match="mode 'joints'"):
        CommandState(JointStateSolver.from_file(package / "config" / "joint_states.json"),
                     "joints")


def test_the_package_is_reproducible(left, tmp_path):
    from meii_model.writers.ros2 import solver_source

    solver_source.clear_caches()  # the solver written again from the sources, not a cache
    again = build("left", subject_path=SUBJECT, out=tmp_path / "x" / "left",
                  formats="ros2").out_dir  # fmt: skip
    name = "meii_exo_left_description"
    files = sorted(p.relative_to(left / name) for p in (left / name).rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again / name) for p in (again / name).rglob("*")
                           if p.is_file())  # fmt: skip
    for rel in files:
        assert (again / name / rel).read_bytes() == (left / name / rel).read_bytes(), rel


def test_the_package_takes_the_users_meshes(left, tmp_path):
    """``build --mesh-dir`` with one part of the user's CAD: that mesh goes in, every other
    body keeps its generated meshes."""
    import trimesh

    user = tmp_path / "cad"
    user.mkdir()
    mesh = trimesh.load_mesh(left / "meshes" / "forearm.stl")
    mesh.apply_scale(1.01)
    mesh.export(user / "forearm.stl")
    out = build("left", out=tmp_path / "b", formats="ros2", mesh_dir=user).out_dir
    package = out / "meii_exo_left_description" / "meshes"
    assert (package / "forearm.stl").read_bytes() == (user / "forearm.stl").read_bytes()
    assert (package / "forearm.stl").read_bytes() != (left / "meshes" / "forearm.stl").read_bytes()
    kept = {p.name for p in (left / "meshes").iterdir()} - {"forearm.stl", "forearm_collision.stl"}
    assert len(kept) == 28
    for name in kept:
        assert (package / name).read_bytes() == (left / "meshes" / name).read_bytes(), name


@pytest.fixture(scope="module")
def named(tmp_path_factory) -> Path:
    """A right-arm package named by --package-name, built y-up on request."""
    out = tmp_path_factory.mktemp("named") / "right"
    result = CliRunner().invoke(cli, ["build", "--arm", "right", "--out", str(out), "--formats",
                                      "ros2", "--package-name", "my_exo", "--up", "y"])  # fmt: skip
    assert result.exit_code == 0, result.output
    return out


def test_package_name_names_the_package_everywhere(named, monkeypatch):
    package = named / "my_exo"
    assert sorted(p.name for p in named.iterdir()) == ["manifest.json", "my_exo"]
    parsed = catkin_package.parse_package(package / "package.xml")
    assert parsed.name == "my_exo"
    assert re.search(r"^project\(my_exo NONE\)$", (package / "CMakeLists.txt").read_text(), re.M)
    uris = re.findall(r'filename="([^"]+)"', (package / "urdf" / "meii_exo.urdf").read_text())
    assert uris and all(u.startswith("package://my_exo/meshes/") for u in uris)
    nodes, _ = _launch(package / "launch" / ros2.LAUNCH, {"my_exo": package}, monkeypatch)
    assert "my_exo" in nodes
    # Neither default package name anywhere in the package's text files.
    defaults = re.compile(r"meii_exo_(right_|left_)?description")
    for path in package.rglob("*"):
        if path.is_file() and path.suffix != ".stl":
            assert not defaults.search(path.read_text(encoding="utf-8")), path


def test_a_y_up_package_has_its_grid_in_the_xz_plane(named):
    package = named / "my_exo"
    assert json.loads((named / "manifest.json").read_text())["up"] == "y"
    config = yaml.safe_load((package / "rviz" / "display.rviz").read_text())
    grid = next(d for d in config["Visualization Manager"]["Displays"]
                if d["Class"] == "rviz_default_plugins/Grid")  # fmt: skip
    assert grid["Plane"] == "XZ"
    # Frame 0 is the root (no z-up frame above it), and the view looks at the same point of
    # frame 0 as the z-up package's view does of its world.
    assert "world_y_up" not in (package / "urdf" / "meii_exo.urdf").read_text()
    focal = config["Visualization Manager"]["Views"]["Current"]["Focal Point"]
    z_up = yaml.safe_load(ros2.rviz_bytes("z"))["Visualization Manager"]["Views"]["Current"]
    point = np.array([focal[a] for a in "XYZ"])
    np.testing.assert_allclose(Z_UP_ROTATION @ point,
                               [z_up["Focal Point"][a] for a in "XYZ"], atol=1e-15)


def test_package_name_without_a_package_to_name_is_refused(tmp_path):
    result = CliRunner().invoke(cli, ["build", "--out", str(tmp_path / "b"), "--formats", "urdf",
                                      "--package-name", "my_exo"])  # fmt: skip
    assert result.exit_code == 2 and "--formats ...,ros2" in result.output
    assert not (tmp_path / "b").exists()


def test_the_packages_python_is_the_node_its_solver_and_the_launch_file(package):
    """Every .py the writer puts in the package parses as Python 3.10 (ROS 2 Humble); the
    scripts are the node and the solver that tests/writers/test_ros2_solver.py runs."""
    import ast

    from meii_model.robot.model import build_model
    from meii_model.robot.subject import load_subject
    from meii_model.writers.ros2.solver_source import OLDEST_PYTHON, solver_bytes

    files = sorted(p.relative_to(package).as_posix() for p in package.rglob("*.py"))
    assert files == [f"launch/{ros2.LAUNCH}", f"scripts/{ros2.NODE}", f"scripts/{ros2.SOLVER}"]
    for name in files:
        ast.parse((package / name).read_text(encoding="utf-8"), name, feature_version=OLDEST_PYTHON)
    static = Path(ros2.package.__file__).parent / "package_files" / ros2.NODE
    assert (package / "scripts" / ros2.NODE).read_bytes() == static.read_bytes()
    model = build_model("left", load_subject(SUBJECT))
    assert (package / "scripts" / ros2.SOLVER).read_bytes() == solver_bytes(model)
