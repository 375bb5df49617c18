"""A URDF every simulator loads whole: sdformat's inertial rule, limits, the up axis."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.engines import yourdfpy_engine
from meii_model.kinematics.serial import ACTUATED, FIXED
from meii_model.params import ACTUATED as HARDWARE
from meii_model.robot.model import ARMS, build_model
from meii_model.validate import tolerances
from meii_model.validate.checks.inertia import read_urdf
from meii_model.writers import WriteOptions, urdf
from meii_model.writers._format import Z_UP_FRAME0, Z_UP_ROTATION
from tests.conftest import configurations

MODELS = {arm: build_model(arm) for arm in ARMS}
CASES = [(arm, up) for arm in ARMS for up in ("y", "z")]
Q_BATCH = st.lists(configurations(MODELS["right"]), min_size=1, max_size=3).map(np.array)


def parse(arm: str, up: str) -> etree._Element:
    return etree.fromstring(urdf.to_bytes(MODELS[arm], WriteOptions(up=up)))


def sdformat_keeps(link: etree._Element) -> list[str]:
    """sdformat's rule for a link on a movable joint (what makes Gazebo drop it and all
    below it): a positive mass and a physically valid inertia (positive principal moments
    that meet the triangle inequality). The problems, none when it holds."""
    inertial = link.find("inertial")
    if inertial is None:
        return ["no <inertial>"]
    mass = float(inertial.find("mass").get("value"))
    data = read_urdf(etree.fromstring(b"<robot>" + etree.tostring(link) + b"</robot>"))
    moments = np.linalg.eigvalsh(data[link.get("name")].inertia)
    problems = [] if mass > 0 else [f"mass {mass}"]
    if not moments[0] > 0:
        problems.append(f"principal moments {moments}")
    if moments[0] + moments[1] < moments[2] * (1 - 1e-12):
        problems.append(f"triangle inequality {moments}")
    return problems


@pytest.mark.parametrize("case", CASES)
def test_every_link_below_the_root_meets_sdformats_inertial_rule(case):
    root = parse(*case)
    links = {el.get("name"): el for el in root.findall("link")}
    children = {el.find("child").get("link") for el in root.findall("joint")}
    moving = {el.find("child").get("link") for el in root.findall("joint")
              if el.get("type") != FIXED}  # fmt: skip
    assert moving and moving <= children
    for name in children:  # moving links, and fixed ones (sdformat lumps them into parents)
        assert sdformat_keeps(links[name]) == [], name
    [top] = set(links) - children
    assert top == "world"


@pytest.mark.parametrize("case", CASES)
def test_the_total_mass_is_the_models(case):
    masses = read_urdf(parse(*case))
    total = sum(d.mass for d in masses.values() if d is not None)
    assert abs(total - MODELS[case[0]].total_mass) < tolerances.TOTAL_MASS
    assert total > MODELS[case[0]].total_mass  # the stand-ins are there, and only they


@pytest.mark.parametrize("arm", ARMS)
def test_the_five_actuated_joints_carry_the_hardware_limits(arm):
    joints = {el.get("name"): el for el in parse(arm, "y").findall("joint")}
    actuated = [c for c in MODELS[arm].coordinates if c.role == ACTUATED]
    assert {c.name for c in actuated} == set(HARDWARE)
    for c in actuated:
        limit = joints[c.name].find("limit")
        assert float(limit.get("effort")) == HARDWARE[c.name].effort > 0
        assert float(limit.get("velocity")) == HARDWARE[c.name].velocity > 0


@settings(max_examples=5, deadline=None)
@given(q=Q_BATCH)
def test_z_up_is_the_same_robot_turned_so_that_frame_0_y_is_up(tmp_path_factory, q):
    folder = tmp_path_factory.mktemp("up")
    for arm in ARMS:
        poses = {}
        for up in ("y", "z"):
            path = urdf.write(MODELS[arm], folder / f"{arm}_{up}", WriteOptions(up=up))[0]
            poses[up] = yourdfpy_engine.load(path, meshes=False).link_poses(q)
        turn = np.eye(4)
        turn[:3, :3] = Z_UP_ROTATION
        assert np.allclose(poses["z"][Z_UP_FRAME0], turn, atol=1e-15)
        assert np.array_equal(Z_UP_ROTATION @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
        for link, pose in poses["y"].items():
            if link == "world":
                continue
            assert np.max(np.abs(poses["z"][link] - turn @ pose)) < 1e-12, link
