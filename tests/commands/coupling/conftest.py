"""Shared couplings: the fetched Pose2Sim model, fitted once per session (the embedded arm's:
tests/commands/conftest.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.conftest import REPO

HUMAN_MODELS = REPO / ".cache" / "human-models"
SIMPLE = "Model_Pose2Sim_simple.osim"
MUSCLES = "Model_Pose2Sim_muscles_flex.osim"


def human_model(name: str) -> Path:
    """A third-party model fetched by ``make human-models``. Skipped where it is absent,
    except in CI, where it must be there."""
    path = HUMAN_MODELS / name
    if not path.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing: run `make human-models` (make test does)")
        pytest.skip(f"{path} is absent: run `make human-models`")
    return path


@pytest.fixture(scope="session")
def simple_model() -> Path:
    return human_model(SIMPLE)


@pytest.fixture(scope="session")
def coupled_pose2sim(tmp_path_factory, simple_model):
    """side -> CoupleResult of the Pose2Sim simple model."""
    from meii_model.commands.coupling.couple import couple

    root = tmp_path_factory.mktemp("pose2sim")
    return {side: couple(simple_model, side, out=root / side) for side in ("right", "left")}


MYOARM = "myoarm/arm/myoarm.xml"


@pytest.fixture(scope="session")
def myoarm_model() -> Path:
    return human_model(MYOARM)


@pytest.fixture(scope="session")
def coupled_myoarm(tmp_path_factory, myoarm_model):
    """CoupleResult of MyoSuite's MyoArm (right), coupled once per session."""
    from meii_model.commands.coupling.couple import couple

    return couple(myoarm_model, "right", out=tmp_path_factory.mktemp("myoarm") / "right")


def arm_file(tmp_path: Path, side: str = "right", edit=None, name: str = "arm.osim") -> Path:
    """The embedded arm's .osim, edited by ``edit(root)``, written to ``tmp_path/name``."""
    from lxml import etree

    from meii_model.commands.coupling.arm import arm_element
    from meii_model.robot.subject import BodySize

    root = arm_element(side, BodySize())
    if edit is not None:
        edit(root)
    path = tmp_path / name
    path.write_bytes(etree.tostring(root))
    return path


def rename_coordinates(root, names: dict[str, str]) -> None:
    """Rename coordinates and every TransformAxis that names them."""
    for coordinate in root.iter("Coordinate"):
        coordinate.set("name", names.get(coordinate.get("name"), coordinate.get("name")))
    for axis in root.iter("TransformAxis"):
        element = axis.find("coordinates")
        if element.text:
            element.text = names.get(element.text, element.text)


def elbow_on_ground(root) -> None:
    """A forearm-and-hand model: no upper arm; the elbow joint hangs from ground where the
    upper arm held it."""
    bodies = root.find(".//BodySet/objects")
    side = next(b.get("name") for b in bodies if b.get("name").startswith("humerus_"))[-1]
    bodies.remove(bodies.find(f"Body[@name='humerus_{side}']"))
    joints = root.find(".//JointSet/objects")
    joints.remove(joints.find(f"WeldJoint[@name='shoulder_{side}']"))
    frame = joints.find(f"CustomJoint[@name='elbow_{side}']/frames/PhysicalOffsetFrame")
    frame.find("socket_parent").text = "/ground"
