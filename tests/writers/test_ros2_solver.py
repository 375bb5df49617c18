"""The ROS 2 package runs without meii_model: its node's solver against the project's.

The package's Python files (the node, its generated solver, the launch file) are read as a
ROS 2 Humble machine would: they parse with Python 3.10's grammar, import only what a ROS
machine has (rclpy, sensor_msgs, the launch packages, numpy, the standard library) and use no
name they do not define. Then the node and its solver run in a Python started with ``-I -S``
(no site-packages, no environment, no working directory) that sees numpy and nothing else:
meii_model cannot be imported there. One such process serves the session; hypothesis draws
poses across the range of motion of both arms, in both input modes, and the node's joint
states must equal ``JointStateSolver``'s to 1e-12 (rad, m), its refusals the same refusals.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.errors import InputError, SolverError
from meii_model.kinematics.rps import solve_inverse
from meii_model.robot.model import build_model
from meii_model.writers import ros2
from meii_model.writers.ros2.joint_states import INPUTS, JointStateSolver, config_bytes
from meii_model.writers.ros2.solver_source import OLDEST_PYTHON, solver_bytes
from tests.conftest import ALPHA_BETA, XC

#: Agreement of the node's joint states with the project's (rad, m).
AGREEMENT = 1e-12
#: What the package's Python may import on a ROS 2 machine besides the standard library.
ROS_MODULES = {"rclpy", "sensor_msgs", "launch", "launch_ros", "ament_index_python"}
ARMS = ("right", "left")

#: The process without meii_model: loads each arm's node (which loads its solver) and
#: answers one JSON request per line, {"arm", "mode", "values"} -> {"q"} or {"refused"}.
SERVER = r"""
import importlib.util, json, sys
sys.path.insert(0, sys.argv[1])  # numpy, alone
try:
    import meii_model
except ImportError:
    pass
else:
    raise SystemExit("meii_model is importable")
solvers = {}
for arm, folder in json.loads(sys.argv[2]).items():
    spec = importlib.util.spec_from_file_location(f"node_{arm}", f"{folder}/scripts/NODE")
    node = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(node)
    state = node.make_state(f"{folder}/config/joint_states.json", "actuated")
    solvers[arm] = state.solver
outside = sorted({m.split(".")[0] for m in sys.modules} - set(sys.stdlib_module_names))
print(json.dumps({"modules": outside, "path": sys.path}), flush=True)
for line in sys.stdin:
    request = json.loads(line)
    try:
        q = solvers[request["arm"]].solve(request["values"], request["mode"])
        reply = {"q": [float(v) for v in q]}
    except Exception as exc:
        reply = {"refused": f"{type(exc).__name__}: {exc}"}
    print(json.dumps(reply), flush=True)
"""


#: Loading a generated package's scripts writes no __pycache__ into it (tests/writers/conftest.py).
pytestmark = pytest.mark.usefixtures("no_bytecode")


@pytest.fixture(scope="module")
def models() -> dict:
    return {arm: build_model(arm) for arm in ARMS}


@pytest.fixture(scope="module")
def packages(models, tmp_path_factory) -> dict[str, Path]:
    """Each arm's scripts/ and config/ as the package holds them (the writer's own bytes)."""
    root = tmp_path_factory.mktemp("ros2_packages")
    folders = {}
    for arm, model in models.items():
        folder = root / ros2.package_name(model)
        (folder / "scripts").mkdir(parents=True)
        (folder / "config").mkdir()
        (folder / "scripts" / ros2.NODE).write_bytes(
            (Path(ros2.package.__file__).parent / "package_files" / ros2.NODE).read_bytes())
        (folder / "scripts" / ros2.SOLVER).write_bytes(solver_bytes(model))
        (folder / "config" / "joint_states.json").write_bytes(config_bytes(model))
        folders[arm] = folder
    return folders


@pytest.fixture(scope="module")
def numpy_only(tmp_path_factory) -> Path:
    """A folder holding numpy (and its bundled libraries) and nothing else."""
    folder = tmp_path_factory.mktemp("numpy_only")
    site = Path(np.__file__).resolve().parents[1]
    for name in ("numpy", "numpy.libs"):
        if (site / name).exists():
            (folder / name).symlink_to(site / name)
    return folder


@pytest.fixture(scope="module")
def server(packages, numpy_only, tmp_path_factory):
    work = tmp_path_factory.mktemp("ros_machine")
    script = work / "server.py"
    script.write_text(SERVER.replace("NODE", ros2.NODE))
    arms = json.dumps({arm: str(folder) for arm, folder in packages.items()})
    proc = subprocess.Popen([sys.executable, "-I", "-S", "-B", str(script), str(numpy_only), arms],
                            cwd=work, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={})  # fmt: skip
    first = proc.stdout.readline()
    if not first:
        proc.kill()
        pytest.fail(f"the node did not start without meii_model: {proc.stderr.read()}")
    started = json.loads(first)

    def ask(arm: str, mode: str, values) -> dict:
        request = {"arm": arm, "mode": mode, "values": [float(v) for v in values]}
        proc.stdin.write(json.dumps(request) + "\n")
        proc.stdin.flush()
        return json.loads(proc.stdout.readline())

    ask.started = started
    ask.numpy_only = numpy_only
    yield ask
    proc.stdin.close()
    proc.wait(timeout=10)


def test_the_node_runs_on_numpy_and_the_standard_library_alone(server):
    # meii_model refused to import there (else the process had stopped); nothing but numpy
    # and the package's own files was loaded, from the standard library and numpy's folder.
    modules = set(server.started["modules"])
    assert modules <= {"__main__", "numpy", "meii_joint_states", "node_right", "node_left"}
    assert {"numpy", "meii_joint_states"} <= modules
    stdlib = Path(sys.base_prefix).resolve()
    for entry in server.started["path"]:
        assert Path(entry) == server.numpy_only or Path(entry).resolve().is_relative_to(stdlib)
        assert "site-packages" not in entry


def _compare(server, solvers, arm: str, mode: str, values) -> None:
    reply = server(arm, mode, values)
    try:
        expected = solvers[arm].solve(values, mode)
    except (SolverError, InputError) as exc:
        assert reply == {"refused": f"{type(exc).__name__}: {exc}"}
        return
    assert "q" in reply, reply
    assert np.max(np.abs(np.array(reply["q"]) - expected)) <= AGREEMENT


@pytest.fixture(scope="module")
def solvers(models) -> dict:
    return {arm: JointStateSolver.from_model(model) for arm, model in models.items()}


ELBOW = st.floats(-1.5, 0.0)
FOREARM = st.floats(-1.5, 1.5)
#: Rail lengths (m) are drawn as the rails of a wrist pose of the range of motion, each moved
#: by up to this much: most are poses of the wrist, some leave its reach or the rails' travel.
RAIL_NUDGE = st.floats(-0.003, 0.003)


@settings(max_examples=40, deadline=None)
@given(arm=st.sampled_from(ARMS), elbow=ELBOW, forearm=FOREARM, alpha=ALPHA_BETA,
       beta=ALPHA_BETA, xc=XC)  # fmt: skip
def test_anatomical_states_equal_the_projects(server, solvers, arm, elbow, forearm, alpha,
                                              beta, xc):  # fmt: skip
    _compare(server, solvers, arm, "anatomical", [elbow, forearm, alpha, beta, xc])


@settings(max_examples=40, deadline=None)
@given(arm=st.sampled_from(ARMS), elbow=ELBOW, forearm=FOREARM, alpha=ALPHA_BETA,
       beta=ALPHA_BETA, xc=XC, nudge=st.tuples(RAIL_NUDGE, RAIL_NUDGE, RAIL_NUDGE))  # fmt: skip
def test_actuated_states_equal_the_projects(server, solvers, arm, elbow, forearm, alpha, beta,
                                            xc, nudge):  # fmt: skip
    rails = solve_inverse(alpha, beta, xc)[0, 3:6] + np.array(nudge)
    _compare(server, solvers, arm, "actuated", [elbow, forearm, *rails])


def test_reachable_poses_are_solved_not_only_refused(server, solvers):
    """The comparisons above are not all refusals: the neutral pose and a tilted wrist are
    solved by both, in both modes."""
    for arm in ARMS:
        neutral = solvers[arm].neutral
        for mode in INPUTS:
            values = [neutral[mode][name] for name in INPUTS[mode]]
            assert "q" in server(arm, mode, values)
            _compare(server, solvers, arm, mode, values)
        _compare(server, solvers, arm, "anatomical", [-0.8, 0.3, 0.2, -0.1, 0.09])


def _python_files(packages) -> dict[str, str]:
    files = {}
    for folder in packages.values():
        for path in sorted(folder.rglob("*.py")):
            files[f"{folder.name}/{path.relative_to(folder)}"] = path.read_text(encoding="utf-8")
    launch = Path(ros2.package.__file__).parent / "package_files" / ros2.LAUNCH
    files["launch/" + ros2.LAUNCH] = ros2.launch_bytes("meii_exo_right_description").decode()
    assert launch.is_file()
    return files


def test_every_python_file_of_the_package_parses_as_python_3_10(packages):
    files = _python_files(packages)
    assert len(files) == 5  # two nodes, two solvers, the launch file
    for name, source in files.items():
        ast.parse(source, filename=name, feature_version=OLDEST_PYTHON)


def _imported(source: str) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module != "__future__":
            found.add((node.module or "").split(".")[0])
    return found


def test_the_package_imports_only_what_a_ros_machine_has(packages):
    for name, source in _python_files(packages).items():
        outside = _imported(source) - set(sys.stdlib_module_names)
        if name.endswith(ros2.SOLVER):
            assert outside == {"numpy"}, name
        elif name.endswith(ros2.NODE):
            assert outside == {"rclpy", "sensor_msgs"}, name
        else:
            assert outside <= ROS_MODULES and "ament_index_python" in outside, name


def test_the_packages_python_uses_no_name_it_does_not_define(packages, tmp_path):
    """pyflakes' undefined-name checks (through ruff) on every file: a branch the
    comparisons do not reach still has every name it calls."""
    files = _python_files(packages)
    for i, source in enumerate(files.values()):
        (tmp_path / f"f{i}.py").write_text(source)
    ruff = Path(sys.executable).with_name("ruff")
    proc = subprocess.run([str(ruff), "check", "--no-cache", "--isolated", "--select",
                           "F821,F822,F823,F811", str(tmp_path)], capture_output=True,
                          text=True, check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stdout


def test_the_solver_carries_the_builds_constants_as_literals(models):
    """The parameters and geometry are literals of the file, not computed from meii_model:
    a changed parameter set changes them (and nothing imports the project)."""
    from dataclasses import replace

    model = models["right"]
    source = solver_bytes(model).decode()
    assert f"a5={model.params.kin.a5!r}" in source and f"R={model.params.kin.R!r}" in source
    tampered = replace(model.params, kin=replace(model.params.kin, R=0.105))
    other = solver_bytes(replace(model, params=tampered)).decode()
    assert "R=0.105" in other and other != source
