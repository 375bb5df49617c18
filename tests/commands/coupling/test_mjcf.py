"""The exo on MyoSuite's MyoArm in MuJoCo: one MJCF, the exo as its writer makes it, the arm
with every muscle, the cuffs holding, the loops closed, no warnings; short horizons only
(the speed and the 1 s runs beside their baselines: benchmarks/bench_couple_mjcf.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from lxml import etree

from meii_model.commands.coupling.assemble_mjcf import COUPLED_MJCF, CUFF_PREFIX, TIMESTEP
from meii_model.commands.coupling.human_mjcf import compile_file, flatten
from meii_model.commands.coupling.options import DEFAULT_CUFF
from meii_model_cli.main import cli

mujoco = pytest.importorskip("mujoco")
ACTIVE = 0.3  # every muscle's control when they are active: a strong co-contraction


@pytest.fixture(scope="module")
def coupled(coupled_myoarm):
    model = compile_file(coupled_myoarm.out_dir / COUPLED_MJCF, COUPLED_MJCF)
    return coupled_myoarm, model


def _run(model, seconds, muscles=0.0, elbow_torque=0.0):
    """From the neutral keyframe: (worst loop gap m, exo elbow change, human elbow change
    (rad), warnings)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("neutral").id)
    human = [i for i in range(model.nu) if not model.actuator(i).name.startswith("exo/")]
    data.ctrl[human] = muscles
    data.ctrl[model.actuator("exo/elbow_flexion_motor").id] = elbow_torque
    loops = [(model.eq_obj1id[i], model.eq_obj2id[i]) for i in range(model.neq)
             if model.eq(i).name.endswith("_closure")]  # fmt: skip
    assert len(loops) == 2
    exo = model.jnt_qposadr[model.joint("exo/elbow_flexion").id]
    arm = model.jnt_qposadr[model.joint("elbow_flexion").id]
    start = data.qpos[[exo, arm]].copy()
    worst = 0.0
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
        worst = max(worst, *(np.linalg.norm(data.site_xpos[a] - data.site_xpos[b])
                             for a, b in loops))  # fmt: skip
    change = data.qpos[[exo, arm]] - start
    return worst, change[0], change[1], int(sum(w.number for w in data.warning))


def test_the_coupled_model_loads_at_its_neutral_keyframe_with_loops_and_cuffs_closed(coupled):
    result, model = coupled
    check = result.report["load_check"]
    assert check["warnings"] == 0 and check["constraint_error_m"] < 1e-9
    assert check["muscles"] == 63
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("neutral").id)
    mujoco.mj_forward(model, data)
    names = {model.eq(i).name for i in range(model.neq)}
    assert {"cuff/upper_arm", "cuff/forearm", "cuff/handle", "exo/rail2_ring_closure"} <= names
    rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert np.abs(data.efc_pos[rows]).max() < 1e-9
    assert model.opt.timestep == TIMESTEP and model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4


def test_the_arm_keeps_every_muscle_and_tendon_and_the_exo_every_part(coupled, myoarm_model):
    result, model = coupled
    human = compile_file(myoarm_model, "myoarm")
    exo = compile_file(result.out_dir / "exo" / "meii_exo.xml", "exo")
    names = {mujoco.mjtObj.mjOBJ_ACTUATOR: "nu", mujoco.mjtObj.mjOBJ_TENDON: "ntendon"}
    for kind, count in names.items():
        assert getattr(model, count) == getattr(human, count) + getattr(exo, count)
        for source, prefix in ((human, ""), (exo, "exo/")):
            for i in range(getattr(source, count)):
                assert mujoco.mj_name2id(model, kind, prefix + mujoco.mj_id2name(
                    source, kind, i)) >= 0  # fmt: skip
    for i in range(human.nu):  # the muscles as MuJoCo compiled the file alone
        twin = model.actuator(human.actuator(i).name)
        assert np.array_equal(twin.gainprm, human.actuator(i).gainprm)
        assert np.array_equal(twin.lengthrange, human.actuator(i).lengthrange)
    for i in range(1, human.nbody):  # the person's masses, however the file made them
        twin = model.body(human.body(i).name) if human.body(i).name else None
        if twin is not None:
            assert twin.mass[0] == pytest.approx(human.body(i).mass[0], rel=1e-12)
            assert np.allclose(twin.inertia, human.body(i).inertia, rtol=1e-12, atol=0)
    for i in range(1, exo.nbody):  # and the exo's, with its joints' damping and friction
        twin = model.body("exo/" + exo.body(i).name)
        assert twin.mass[0] == exo.body(i).mass[0]
        assert np.array_equal(twin.inertia, exo.body(i).inertia)
    for j in range(exo.njnt):
        twin = model.joint("exo/" + exo.joint(j).name)
        dof, own = twin.dofadr[0], exo.jnt_dofadr[j]
        assert model.dof_damping[dof] == exo.dof_damping[own]
        assert model.dof_frictionloss[dof] == exo.dof_frictionloss[own]
        assert np.array_equal(twin.range, exo.joint(j).range)


def test_the_exo_never_touches_the_person(coupled):
    _, model = coupled
    exo = np.array([model.body(int(b)).name.startswith("exo/") for b in model.geom_bodyid])
    contype, conaffinity = model.geom_contype, model.geom_conaffinity
    for one in np.flatnonzero(exo):
        for two in np.flatnonzero(~exo):
            assert not (contype[one] & conaffinity[two]) and not (contype[two] & conaffinity[one])
    assert any(contype[g] for g in np.flatnonzero(exo))  # it still collides with itself


def test_the_cuffs_are_the_bushings_springs(coupled):
    result, model = coupled
    for cuff in ("upper_arm", "forearm", "handle"):
        joints = [model.joint(f"{CUFF_PREFIX}{cuff}_{a}") for a in ("x", "y", "z", "rotation")]
        for joint in joints[:3]:
            assert joint.stiffness[0] == DEFAULT_CUFF.translational_stiffness
            assert model.dof_damping[joint.dofadr[0]] == DEFAULT_CUFF.translational_damping
        assert joints[3].stiffness[0] == DEFAULT_CUFF.rotational_stiffness
        assert np.all(model.dof_damping[joints[3].dofadr[0]:][:3] ==
                      DEFAULT_CUFF.rotational_damping)  # fmt: skip
    assert result.report["cuffs"]["forearm"]["human_body"] == "ulna"


def test_torque_on_the_exo_elbow_moves_the_human_elbow_alike(coupled):
    """The cuffs hold: the exo's elbow motor lifts the arm, and the human's elbow follows the
    exo's by the mapping (sign +1), against a run without the torque."""
    result, model = coupled
    assert result.report["mapping"]["elbow"]["sign"] == 1
    _, exo_rest, human_rest, _ = _run(model, 0.3)
    _, exo_lift, human_lift, warnings = _run(model, 0.3, elbow_torque=8.0)
    exo, human = exo_lift - exo_rest, human_lift - human_rest
    assert exo > math.radians(10) and warnings == 0
    assert human == pytest.approx(exo, rel=0.1)


@pytest.mark.parametrize("muscles", [0.0, ACTIVE])
def test_the_loops_stay_closed_for_a_second_with_muscles_active_or_not(coupled, muscles):
    _, model = coupled
    gap, _, _, warnings = _run(model, 1.0, muscles=muscles)
    assert gap < 1e-5 and warnings == 0


def test_the_report_and_summary_are_the_opensim_couplings(coupled, coupled_embedded):
    from meii_model.commands.coupling.couple import summary

    result, _ = coupled
    other = coupled_embedded["right"]

    def keys(value, path=""):
        if isinstance(value, dict) and not path.endswith(("renamed", "bodies", "values",
                                                          "units", "cuffs", "mapping")):
            return {f"{path}/{k}" for k, v in value.items() for k in keys(v, f"{path}/{k}")
                    } | {path}  # fmt: skip
        return {path}

    assert keys(result.report) == keys(other.report)
    assert result.report["engine"] == "mujoco" and result.report["coupled_model"] == COUPLED_MJCF
    ours, theirs = summary(result), summary(other)
    assert len(ours) == len(theirs) + 0 and ours[-1].startswith(f"  files: {COUPLED_MJCF}, ")
    for a, b in zip(ours[1:-1], theirs[1:-1], strict=True):
        assert a.split()[:2] == b.split()[:2]
    misfit = result.report["misalignment"]
    assert max(m["angle_deg"] for m in misfit.values()) < 5.0
    assert max(m["distance_m"] for m in misfit.values()) < 0.006


def test_the_person_is_drawn_where_the_arm_is(coupled):
    from meii_model.commands.coupling.picture import human_meshes

    result, _ = coupled
    (triangles, _), = human_meshes(result.out_dir)
    frame0 = np.array(result.report["frame0_in_ground_m"])
    grip = np.array(result.report["human"]["grip_m"]) - frame0
    nearest = np.min(np.linalg.norm(triangles.reshape(-1, 3) - grip, axis=1))
    assert len(triangles) > 10000 and nearest < 0.03  # the hand's bones around the handle


def _two_link_arm(tmp_path, wrist: bool):
    """A small MJCF arm: elbow and pro/sup hinges, and a wrist when asked."""
    root = etree.Element("mujoco", model="small_arm")
    etree.SubElement(root, "compiler", angle="radian")
    world = etree.SubElement(root, "worldbody")
    upper = etree.SubElement(world, "body", name="humerus", pos="0 0 1.2")
    etree.SubElement(upper, "geom", type="capsule", fromto="0 0 0 0 0 -0.28", size="0.03")
    fore = etree.SubElement(upper, "body", name="ulna", pos="0 0 -0.28")
    etree.SubElement(fore, "joint", name="elbow_flexion", axis="0 1 0", range="0 2.2")
    etree.SubElement(fore, "geom", type="capsule", fromto="0 0 0 0 0 -0.26", size="0.02")
    radius = etree.SubElement(fore, "body", name="radius")
    etree.SubElement(radius, "joint", name="pro_sup", axis="0 0 1", range="-1.5 1.5")
    etree.SubElement(radius, "geom", type="sphere", size="0.01")
    if wrist:
        hand = etree.SubElement(radius, "body", name="hand", pos="0 0 -0.26")
        etree.SubElement(hand, "joint", name="flexion", axis="0 1 0", range="-1 1")
        etree.SubElement(hand, "joint", name="deviation", axis="1 0 0", range="-0.3 0.5")
        etree.SubElement(hand, "geom", type="box", size="0.04 0.01 0.04", pos="0 0 -0.05")
    path = tmp_path / "arm.xml"
    path.write_bytes(etree.tostring(root))
    return path


def test_an_mjcf_arm_without_a_wrist_is_refused_in_one_line(tmp_path):
    path = _two_link_arm(tmp_path, wrist=False)
    result = CliRunner().invoke(cli, ["couple", "--human", str(path), "--out",
                                      str(tmp_path / "out")])  # fmt: skip
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "no right wrist: no wrist flexion and no wrist deviation " \
        "coordinate beyond 'pro_sup'" in lines[0]  # fmt: skip
    assert not (tmp_path / "out").exists()


def _forearm_on_world(tmp_path, side: str):
    """A forearm-and-hand MJCF whose elbow hangs from the world, joints named as no family
    names them, a hand mesh in ``meshes/``; the left one the right's mirror image through the
    sagittal plane (world y = 0: a hinge axis a becomes -M a)."""
    import trimesh

    sign = 1 if side == "right" else -1
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box((0.08, 0.02, 0.08)).export(tmp_path / "meshes" / "hand.stl")
    root = etree.Element("mujoco", model=f"forearm_{side}")
    etree.SubElement(root, "compiler", angle="radian", meshdir="meshes")
    asset = etree.SubElement(root, "asset")
    etree.SubElement(asset, "mesh", name="hand", file="hand.stl")
    world = etree.SubElement(root, "worldbody")
    fore = etree.SubElement(world, "body", name="ulna", pos="0 0 0.92")
    etree.SubElement(fore, "joint", name="EL", axis="0 1 0", range="0 2.2")
    etree.SubElement(fore, "geom", type="capsule", fromto="0 0 0 0 0 -0.26", size="0.02")
    radius = etree.SubElement(fore, "body", name="radius")
    etree.SubElement(radius, "joint", name="PS", axis=f"0 0 {sign}", range="-1.5 1.5")
    etree.SubElement(radius, "geom", type="sphere", size="0.01")
    hand = etree.SubElement(radius, "body", name="hand", pos="0 0 -0.26")
    etree.SubElement(hand, "joint", name="WF", axis="0 1 0", range="-1 1")
    etree.SubElement(hand, "joint", name="WD", axis=f"{sign} 0 0", range="-0.3 0.5")
    etree.SubElement(hand, "geom", type="mesh", mesh="hand", pos="0 0 -0.05")
    path = tmp_path / f"{side}.xml"
    path.write_bytes(etree.tostring(root))
    return path


def test_a_mirrored_left_forearm_on_the_world_with_unknown_names_is_coupled(tmp_path):
    import shutil

    from meii_model.commands.coupling.couple import couple, summary

    path = _forearm_on_world(tmp_path, "left")
    refused = CliRunner().invoke(cli, ["couple", "--human", str(path), "--side", "right",
                                       "--out", str(tmp_path / "no")])  # fmt: skip
    assert refused.exit_code == 2 and len(refused.stderr.splitlines()) == 1
    assert refused.stderr.strip().endswith("no right arm (the model has a left arm); use "
                                           "--side left")  # fmt: skip
    result = couple(path, "left", out=tmp_path / "out", copy_meshes=True)
    report = result.report
    assert report["human"]["family"] == "found by axes"
    assert report["human"]["bodies"]["upper_arm"] == "world"
    assert report["human"]["shoulder_estimated"] is True
    assert report["human"]["meshes_copied"] == ["hand.stl"]
    assert "  human meshes: 1 copied into human_meshes/" in summary(result)
    assert max(m["angle_deg"] for m in report["misalignment"].values()) < 1e-6
    moved = shutil.move(result.out_dir, tmp_path / "moved")  # the copy travels with it
    model = compile_file(Path(moved) / COUPLED_MJCF, COUPLED_MJCF)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("neutral").id)
    mujoco.mj_forward(model, data)
    rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert np.abs(data.efc_pos[rows]).max() < 1e-9
    assert model.body("cuff/upper_arm").id > 0  # held to the world, the elbow's parent


def test_flattening_makes_every_asset_file_absolute_and_existing(myoarm_model):
    root = flatten(myoarm_model, "myoarm")
    assert root.find(".//include") is None
    files = [e.get("file") for e in root.iter("mesh", "texture") if e.get("file")]
    assert files and all(__import__("os").path.isabs(f) and __import__("os").path.isfile(f)
                         for f in files)  # fmt: skip
