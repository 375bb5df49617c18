"""OpenSim 4.6 as the judge of the .osim file (meii_model.engines.opensim_engine).

- OpenSim loads both arms without a warning and its default pose closes both loops.
- Its forward kinematics equals the paper's (``kinematics.serial.frame_poses``) at
  configurations sampled over the range of motion, the wrist solved by the RPS solver.
- Its own assembler, with the rails locked, finds our forward RPS solution.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from meii_model.errors import InputError, SolverError, ValidationFailed
from meii_model.kinematics.rps import psi_jacobian, solve_rps
from meii_model.kinematics.serial import (
    COORDINATE_INDEX,
    COORDINATES,
    frame_poses,
)
from meii_model.kinematics.serial_map import serial_from_rps
from meii_model.robot import physics
from meii_model.robot.model import DEPENDENT, MIRROR_TRANSFORM, PASSIVE, build_model
from meii_model.writers import osim
from tests.conftest import ALPHA_BETA, XC, configurations

pytest.importorskip("opensim")
from meii_model.engines import opensim_engine  # noqa: E402

ARMS = ("right", "left")
RIGHT = build_model("right")
M4 = MIRROR_TRANSFORM  # the left arm's mirror M = I - 2 n n^T, homogeneous
DEPENDENT_INDEX = [c.q - 1 for c in COORDINATES if c.role == DEPENDENT]
FIXED_INDEX = [c.q - 1 for c in COORDINATES if c.role != DEPENDENT]
RAILS = [COORDINATE_INDEX[f"rail{i}_translation"] for i in (1, 2, 3)]
FORWARD = ("l1", "l2", "l3")


def write_with_meshes(model, folder):
    (path,) = osim.write(model, folder)
    (folder / "meshes").mkdir()
    box = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    for body in model.bodies:
        if body.mesh:
            box.export(folder / "meshes" / body.mesh)
    return path


@pytest.fixture(scope="module")
def models():
    return {arm: build_model(arm) for arm in ARMS}


@pytest.fixture(scope="module")
def engines(models, tmp_path_factory):
    return {
        arm: opensim_engine.load(write_with_meshes(model, tmp_path_factory.mktemp(arm)))
        for arm, model in models.items()
    }


def forward_rps_q(model, rails) -> np.ndarray:
    """q (18,): the model's defaults with q9..q17 from our forward RPS solution."""
    q = model.default_q.copy()
    q[8:17] = serial_from_rps(solve_rps(rails, given=FORWARD).q)[0]
    return q


@st.composite
def wrist_rails(draw):
    """Rail lengths (3,) of a reachable wrist pose: alpha, beta in +-30 deg, xc in range."""
    sol = solve_rps(np.array([[draw(ALPHA_BETA), draw(ALPHA_BETA), draw(XC)]]))
    assume(bool(sol.ok[0]))
    return sol.q[0, 3:6]


# --------------------------------------------------------------------------------------
# Loading and the default pose.


@pytest.mark.parametrize("arm", ARMS)
def test_loads_without_warning_and_default_pose_closes_the_loops(engines, models, arm):
    engine, model = engines[arm], models[arm]
    assert engine.log == ""
    # 3 per PointConstraint, 6 for the wrist body's weld, 1 per locked (passive) coordinate.
    n_passive = sum(c.role == PASSIVE for c in model.coordinates)
    assert engine.default_constraint_errors.shape == (6 + 6 + n_passive,)
    assert np.max(np.abs(engine.default_constraint_errors)) < 1e-9
    assert engine.locked == tuple(c.role == PASSIVE for c in model.coordinates)
    passive = [c.q - 1 for c in model.coordinates if c.role == PASSIVE]
    np.testing.assert_array_equal(engine.default_q[passive], model.default_q[passive])
    # The closure points sit on the serial chain's bearing 1 (docs/kinematics.md): initSystem
    # finds the loops closed and keeps the default pose to the last bit.
    np.testing.assert_array_equal(engine.default_q, model.default_q)
    assert np.max(np.abs(engine.default_constraint_errors)) < 1e-12


def test_missing_file_and_broken_files_are_refused(models, tmp_path):
    with pytest.raises(InputError, match="no such"):
        opensim_engine.load(tmp_path / "absent.osim")
    garbage = tmp_path / "garbage.osim"
    garbage.write_text("<OpenSimDocument><Model", encoding="utf-8")
    with pytest.raises(ValidationFailed, match="cannot load"):
        opensim_engine.load(garbage)
    (path,) = osim.write(models["right"], tmp_path / "renamed")
    text = path.read_text(encoding="utf-8").replace("handle_position", "handle_slide")
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValidationFailed, match="handle_position"):
        opensim_engine.load(path)


def test_no_opensim_log_is_left_in_the_working_directory(models, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (path,) = osim.write(models["right"], tmp_path / "model")  # no meshes: warnings
    assert opensim_engine.load(path).log != ""
    assert not (tmp_path / "opensim.log").exists()


# --------------------------------------------------------------------------------------
# Forward kinematics.


@pytest.mark.parametrize("arm", ARMS)
@settings(max_examples=100, deadline=None)
@given(q=configurations(RIGHT))
def test_every_table7_frame_is_the_papers(engines, models, arm, q):
    model = models[arm]
    poses = engines[arm].link_poses(q)
    reference = frame_poses(q, model.params.kin)
    for frame, body in model.frame_bodies.items():
        expected = reference[frame][0]
        if arm == "left":
            expected = M4 @ expected @ M4
        np.testing.assert_allclose(poses[body][0], expected, rtol=0, atol=1e-9, err_msg=body)


@settings(max_examples=25, deadline=None)
@given(q=st.lists(configurations(RIGHT), min_size=1, max_size=4))
def test_link_poses_equal_the_models_joints_and_mirror(engines, models, q):
    q = np.array(q)
    right = engines["right"].link_poses(q)
    left = engines["left"].link_poses(q)
    expected = models["right"].link_poses(q)
    wrist = physics.wrist_body(models["right"])
    assert set(right) == set(left) == set(models["right"].frame_bodies.values()) | {wrist.name}
    centre = np.eye(4)
    centre[:3, 3] = wrist.centre
    expected[wrist.name] = expected[wrist.ring] @ centre  # the wrist body: on the ring's centre
    for name, pose in right.items():
        assert pose.shape == (len(q), 4, 4)
        np.testing.assert_allclose(pose, expected[name], rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(left[name], M4 @ pose @ M4, rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("arm", ARMS)
@settings(max_examples=25, deadline=None)
@given(q=configurations(RIGHT))
def test_loops_close_where_the_rps_solver_says_and_not_elsewhere(engines, arm, q):
    engine = engines[arm]
    errors = engine.constraint_errors(q)
    assert errors.shape == (1, 6 + 6)  # the loops' points, the wrist body's weld
    assert np.max(np.abs(errors)) < 1e-9
    tampered = q.copy()
    tampered[COORDINATE_INDEX["slider2_rotation"]] += 1e-3
    assert np.max(np.abs(engine.constraint_errors(tampered))) > 1e-5


# --------------------------------------------------------------------------------------
# OpenSim's assembler: its forward kinematics of the wrist.


@pytest.mark.parametrize("arm", ARMS)
@settings(max_examples=40, deadline=None)
@given(rails=wrist_rails(), proximal=st.tuples(st.floats(-1.5, 0.0), st.floats(-1.5, 1.5)))
def test_assembler_with_rails_locked_finds_our_forward_solution(engines, models, arm,
                                                                 rails, proximal):  # fmt: skip
    """OpenSim's AssemblySolver (accuracy 1e-10) with the rails locked: the free coordinates
    equal our forward RPS solution to 1e-7. Both solvers start from the same place, the level
    wrist with the mean rail (where ours starts): rails have several assemblies, and near a
    forward singularity a start elsewhere (the default pose) can lead OpenSim to another.

    Even from that start, where the forward problem is ill conditioned (cond(psi_q') above
    1000 = 1e-7 / 1e-10, validation's ASSEMBLY_MAX_CONDITION) the error exceeds 1e-7 or
    OpenSim closes the loops in another mode: at |beta| ~ 27-30 deg and xc ~ 0.04 m (e.g.
    beta = -0.5 rad, xc = 0.043 m: 0.10 rad off), so those rails are not drawn here
    (docs/validation.md, "The assembler's configurations")."""
    engine, model = engines[arm], models[arm]
    expected_qp = solve_rps(rails[None], given=FORWARD)
    assume(bool(expected_qp.ok[0]))
    assume(np.linalg.cond(psi_jacobian(expected_qp.q, FORWARD))[0] <= 1000.0)
    guess = forward_rps_q(model, np.full(3, np.mean(rails)))
    guess[[COORDINATE_INDEX["elbow_flexion"], COORDINATE_INDEX["forearm_pronation"]]] = proximal
    q = engine.assemble_with_rails_locked(rails, guess)
    expected = forward_rps_q(model, rails)
    np.testing.assert_allclose(q[DEPENDENT_INDEX], expected[DEPENDENT_INDEX], rtol=0, atol=1e-7)
    guess[RAILS] = rails
    np.testing.assert_array_equal(q[FIXED_INDEX], guess[FIXED_INDEX])  # locked exactly
    assert np.max(np.abs(engine.constraint_errors(q))) < 1e-10


def test_assembler_refuses_bad_rails_and_reports_failure(engines, models):
    engine, guess = engines["right"], models["right"].default_q
    with pytest.raises(InputError, match="three finite"):
        engine.assemble_with_rails_locked([0.1, 0.1], guess)
    with pytest.raises(InputError, match="rail1_translation"):
        engine.assemble_with_rails_locked([0.2, 0.1, 0.1], guess)
    with pytest.raises(SolverError, match="l1=0.05 m"):
        engine.assemble_with_rails_locked([0.05, 0.133, 0.133], guess)
    # The engine's own state is untouched by a failed or a successful assembly.
    q = models["right"].default_q
    np.testing.assert_allclose(engine.link_poses(q)["handle"], models["right"].link_poses(q)[
        "handle"], rtol=0, atol=1e-12)  # fmt: skip


# --------------------------------------------------------------------------------------
# The round trip: OpenSim's reprint loads again and holds the same default pose.


def _reprint(engine, folder):
    """OpenSim's reprint of the engine's file in ``folder`` (beside links to its meshes), the
    original model and its default state."""
    osim = opensim_engine.opensim_module()
    folder.mkdir()
    (folder / "meshes").symlink_to(engine.path.parent / "meshes", target_is_directory=True)
    model = osim.Model(str(engine.path))
    model.printToXML(str(folder / "reprint.osim"))
    return folder / "reprint.osim", model, model.initSystem()


def _edit(path, xpath, change, name):
    from lxml import etree

    tree = etree.parse(str(path))
    (element,) = tree.getroot().xpath(xpath)
    change(element)
    out = path.with_name(name)
    tree.write(str(out))
    return out


@pytest.mark.parametrize("arm", ARMS)
def test_the_reprint_loads_again_with_the_same_default_pose(engines, arm, tmp_path):
    """printToXML's output reloads without a warning, its default pose closes the loops and
    every body sits where the original's default pose puts it, bit for bit."""
    engine = engines[arm]
    assert opensim_engine.reprint_differences(engine.path) == []
    engine.link_poses(np.tile(engine.default_q, (2, 1)) + 0.01)  # a used engine: the same
    assert opensim_engine.reprint_differences(engine) == []  # what validation passes
    reprinted, model, state = _reprint(engine, tmp_path / "r")
    assert opensim_engine.reload_differences(reprinted, model, state) == []
    osim = opensim_engine.opensim_module()
    with opensim_engine.captured_log() as sink:
        again = osim.Model(str(reprinted))
        again_state = again.initSystem()
        assert sink.getString() == ""
    assert np.max(np.abs(again_state.getQErr().to_numpy())) < 1e-12
    bodies = model.getBodySet()
    for name in ("forearm", "rail2", "wrist_ring", "handle"):
        np.testing.assert_array_equal(
            opensim_engine.ground_pose(again.getBodySet().get(name), again_state),
            opensim_engine.ground_pose(bodies.get(name), state), err_msg=name,
        )  # fmt: skip


def test_a_reprint_that_does_not_reload_the_same_is_caught(engines, tmp_path):
    """Tamper tests of the reload: a moved default, open loops, a new warning, a broken file."""
    engine = engines["left"]
    reprinted, model, state = _reprint(engine, tmp_path / "r")

    def check(path):
        return opensim_engine.reload_differences(path, model, state)

    def add(delta, index=0):
        def change(element):
            values = [float(v) for v in element.text.split()]
            values[index] += delta
            element.text = " ".join(map(repr, values))

        return change

    moved = check(_edit(reprinted, "//Coordinate[@name='elbow_flexion']/default_value",
                        add(1e-3), "moved.osim"))  # fmt: skip
    assert moved and all(line.startswith("reprint body ") for line in moved)
    assert any(line.startswith("reprint body forearm: ") for line in moved)
    assert not any("upper_arm" in line for line in moved)  # before the elbow: unmoved

    def lock(path, name):
        return _edit(path, f"//Coordinate[@name='{name}']/locked",
                     lambda e: setattr(e, "text", "true"), name + ".osim")  # fmt: skip

    path = _edit(reprinted, "//PointConstraint[@name='rail3_ring_closure']/location_body_2",
                 add(0.01, 1), "open.osim")  # fmt: skip
    for name in ("slider1_rotation", "slider2_rotation", "slider3_rotation", "bearing1_roll",
                 "bearing1_yaw", "bearing1_pitch"):  # fmt: skip
        path = lock(path, name)
    open_loops = check(path)
    (qerr,) = [line for line in open_loops if line.startswith("reprint getQErr: ")]
    assert float(qerr.split("open by ")[1].split()[0]) > 1e-3  # of the 0.01 m, relaxed
    assert any(line.startswith("reprint log: ") and "unable to assemble" in line
               for line in open_loops)  # fmt: skip

    mesh = check(
        _edit(
            reprinted,
            "(//Mesh/mesh_file)[1]",
            lambda e: setattr(e, "text", "meshes/nothing.stl"),
            "mesh.osim",
        )
    )
    assert mesh == ["reprint log: OpenSim logged on loading the reprint again: Couldn't find "
                    "file 'meshes/nothing.stl'."]  # fmt: skip
    # ... but a warning the original gives as well is the log check's, not the reload's.
    assert opensim_engine.reload_differences(
        tmp_path / "r" / "mesh.osim", model, state, "Couldn't find file 'meshes/nothing.stl'."
    ) == []  # fmt: skip

    broken = tmp_path / "r" / "broken.osim"
    broken.write_text("<OpenSimDocument><Model", encoding="utf-8")
    (line,) = check(broken)
    assert line.startswith("reprint: OpenSim cannot load its own reprint broken.osim: ")
