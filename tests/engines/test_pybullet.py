"""pybullet loads the URDF whole: no warning, the model's mass, yourdfpy's link poses."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.engines import yourdfpy_engine
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.robot.meshes import committed_mesh_dir
from meii_model.robot.model import ARMS, build_model
from meii_model.writers import WriteOptions, urdf
from tests.conftest import configurations

pybullet = pytest.importorskip("pybullet")

MODELS = {arm: build_model(arm) for arm in ARMS}
CASES = [(arm, up) for arm in ARMS for up in ("y", "z")]
#: pybullet's total mass against the model's (kg): the URDF's stand-in inertials add 1.1e-8.
MASS_TOLERANCE = 1e-4
#: Link poses against yourdfpy (m, rotation-matrix entries): pybullet keeps part of its
#: kinematics in single precision (measured: up to 2.6e-8); a wrong joint is 1e-3 or more.
POSE_TOLERANCE = 1e-6
Q_BATCH = st.lists(configurations(MODELS["right"]), min_size=1, max_size=3).map(np.array)


@pytest.fixture(scope="module")
def urdfs(tmp_path_factory) -> dict:
    out = {}
    for arm, up in CASES:
        folder = tmp_path_factory.mktemp(f"pybullet_{arm}_{up}")
        shutil.copytree(committed_mesh_dir(arm), folder / "meshes")
        out[arm, up] = urdf.write(MODELS[arm], folder, WriteOptions(up=up))[0]
    return out


@pytest.fixture(scope="module")
def client():
    cid = pybullet.connect(pybullet.DIRECT)
    yield cid
    pybullet.disconnect(cid)


@pytest.fixture(scope="module")
def loaded(urdfs, client) -> dict:
    return {case: pybullet.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
            for case, path in urdfs.items()}  # fmt: skip


def _joints(body: int, client: int) -> dict[str, tuple[int, str]]:
    """joint name -> (index, child link name)."""
    out = {}
    for i in range(pybullet.getNumJoints(body, physicsClientId=client)):
        info = pybullet.getJointInfo(body, i, physicsClientId=client)
        out[info[1].decode()] = (i, info[12].decode())
    return out


@pytest.mark.parametrize("case", CASES)
def test_pybullet_loads_the_urdf_with_no_warning(urdfs, client, case, capfd):
    capfd.readouterr()
    body = pybullet.loadURDF(str(urdfs[case]), useFixedBase=True, physicsClientId=client)
    captured = capfd.readouterr()
    assert body >= 0
    text = (captured.out + captured.err).lower()
    assert "warning" not in text and "error" not in text, text
    pybullet.removeBody(body, physicsClientId=client)


@pytest.mark.parametrize("case", CASES)
def test_pybullet_has_every_link_and_the_models_total_mass(loaded, client, case):
    body, model = loaded[case], MODELS[case[0]]
    joints = _joints(body, client)
    links = {link for _, link in joints.values()}
    assert {b.name for b in model.bodies[1:]} <= links
    masses = [pybullet.getDynamicsInfo(body, i, physicsClientId=client)[0]
              for i in range(-1, len(joints))]  # fmt: skip
    assert abs(sum(masses) - model.total_mass) < MASS_TOLERANCE
    assert min(masses[1:]) > 0  # no link left massless (pybullet would make it 1 kg)


@pytest.fixture(scope="module")
def yourdfpy_engines(urdfs) -> dict:
    return {case: yourdfpy_engine.load(path, meshes=False) for case, path in urdfs.items()}


@settings(max_examples=5, deadline=None)
@given(q=Q_BATCH)
def test_pybullet_link_poses_match_yourdfpy(yourdfpy_engines, loaded, client, q):
    for case, body in loaded.items():
        joints = _joints(body, client)
        reference = yourdfpy_engines[case].link_poses(q)
        for k, row in enumerate(q):
            for name, value in zip(COORDINATE_NAMES, row, strict=True):
                pybullet.resetJointState(body, joints[name][0], float(value),
                                         physicsClientId=client)  # fmt: skip
            for index, link in joints.values():
                state = pybullet.getLinkState(body, index, computeForwardKinematics=True,
                                              physicsClientId=client)  # fmt: skip
                position = np.array(state[4])
                rotation = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                expected = reference[link][k]
                assert np.max(np.abs(position - expected[:3, 3])) < POSE_TOLERANCE, (case, link)
                assert np.max(np.abs(rotation - expected[:3, :3])) < POSE_TOLERANCE, (case, link)
