"""The SRDF: the subject's neutral state, passive joints and adjacent links, read by Pinocchio."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import trimesh
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from lxml import etree

from meii_model.engines import pinocchio_engine
from meii_model.errors import InputError
from meii_model.kinematics.serial import COORDINATES, DEPENDENT, PASSIVE
from meii_model.robot.model import ARMS, build_model
from meii_model.robot.subject import FIELD_RANGES, SubjectSettings, check_neutral_reachable
from meii_model.writers import srdf, urdf
from meii_model.writers._format import ZERO_SNAP

MODELS = {arm: build_model(arm) for arm in ARMS}
SUBJECT_FIELDS = (
    "cart_rotation", "cart_x", "cart_z", "slide_height", "shoulder_abduction", "counterweight",
    "handle_position", "elbow_flexion", "forearm_pronation", "wrist_flexion", "wrist_deviation",
)  # fmt: skip
SUBJECTS = st.fixed_dictionaries(
    {name: st.floats(*FIELD_RANGES[name], allow_nan=False) for name in SUBJECT_FIELDS}
)


def reachable_subject(values: dict[str, float]) -> SubjectSettings:
    subject = SubjectSettings(**values)
    try:
        check_neutral_reachable(subject)
    except InputError:
        assume(False)
    return subject


def written(values):
    """What the files hold: every value exactly, round-off below ZERO_SNAP as 0."""
    values = np.asarray(values, dtype=float)
    return np.where(np.abs(values) < ZERO_SNAP, 0.0, values)


def parse(model) -> etree._Element:
    return etree.fromstring(srdf.to_bytes(model))


def group_state(root) -> dict[str, float]:
    state = root.find(f"group_state[@name='{srdf.NEUTRAL_STATE}']")
    assert state.get("group") == srdf.GROUP
    return {el.get("name"): float(el.get("value")) for el in state.findall("joint")}


@pytest.mark.parametrize("arm", ARMS)
def test_group_holds_every_coordinate_joint(arm):
    root = parse(MODELS[arm])
    assert root.get("name") == MODELS[arm].robot_name
    groups = root.findall("group")
    assert [g.get("name") for g in groups] == [srdf.GROUP]
    assert [j.get("name") for j in groups[0].findall("joint")] == [c.name for c in COORDINATES]


@settings(max_examples=15, deadline=None)
@given(arm=st.sampled_from(ARMS), values=SUBJECTS)
def test_neutral_state_is_the_models_default_q_exactly(arm, values):
    model = build_model(arm, reachable_subject(values))
    state = group_state(parse(model))
    assert list(state) == [c.name for c in COORDINATES]
    assert np.array_equal(np.array(list(state.values())), written(model.default_q))
    assert state["cart_x"] == written(values["cart_x"])


def test_passive_joints_are_q1_to_q5_q7_q18_and_dependents_are_named():
    root = parse(MODELS["right"])
    passive = [el.get("name") for el in root.findall("passive_joint")]
    assert passive == [c.name for c in COORDINATES if c.role == PASSIVE]
    assert [c.q for c in COORDINATES if c.name in passive] == [1, 2, 3, 4, 5, 7, 18]
    comments = " ".join(c.text for c in root.iter(etree.Comment))
    for c in COORDINATES:
        if c.role == DEPENDENT:
            assert c.name in comments


@pytest.mark.parametrize("arm", ARMS)
def test_adjacent_links_do_not_collide(arm):
    model = MODELS[arm]
    root = parse(model)
    adjacent = root.xpath("disable_collisions[@reason='Adjacent']")
    pairs = [(el.get("link1"), el.get("link2")) for el in adjacent]
    assert {el.get("reason") for el in root.findall("disable_collisions")} == {"Adjacent",
                                                                                "Default"}
    assert len({frozenset(p) for p in pairs}) == len(pairs)  # each pair once
    unordered = {frozenset(p) for p in pairs}
    links = set(etree.fromstring(urdf.to_bytes(model)).xpath("link/@name"))
    assert set().union(*unordered) <= links
    for joint in model.joints:
        assert frozenset((joint.parent, joint.child)) in unordered, joint.name
    for c in model.closures:
        for pair in ((c.body_1, c.body_2), (c.frame_1, c.frame_2), (c.body_1, c.frame_1)):
            assert frozenset(pair) in unordered, c.name
    # Through the bearing's massless helper links, and rigidly with the ring it carries.
    for other in ("bearing_housing1", "wrist_ring"):
        assert frozenset(("rail1", other)) in unordered
    # Links two joints apart with a body with geometry between them are not adjacent.
    assert frozenset(("forearm", "slider1")) not in unordered
    assert frozenset(("rail1", "handle")) not in unordered


@settings(max_examples=6, deadline=None)
@given(arm=st.sampled_from(ARMS), values=SUBJECTS)
def test_pinocchio_reads_the_neutral_state_as_default_q(tmp_path_factory, arm, values):
    model = build_model(arm, reachable_subject(values))
    out = tmp_path_factory.mktemp("srdf")
    path = urdf.write(model, out)[0]
    srdf_path = srdf.write(model, out)[0]
    engine = pinocchio_engine.load(path)
    pin.loadReferenceConfigurations(engine.model, str(srdf_path), False)
    q = engine.model.referenceConfigurations[srdf.NEUTRAL_STATE]
    assert np.array_equal(engine.from_pinocchio(q), written(model.default_q))


def test_pinocchio_removes_the_disabled_collision_pairs(tmp_path):
    model = MODELS["right"]
    path = urdf.write(model, tmp_path)[0]
    srdf_path = srdf.write(model, tmp_path)[0]
    (tmp_path / "meshes").mkdir()
    for body in model.bodies:
        for name in (body.mesh, body.collision_mesh):
            if name is not None:
                trimesh.creation.box((0.01, 0.01, 0.01)).export(tmp_path / "meshes" / name)
    engine = pinocchio_engine.load(path)
    geometry = engine.collision_model()
    geometry.addAllCollisionPairs()

    def link_pairs():
        frames = [engine.model.frames[g.parentFrame].name for g in geometry.geometryObjects]
        return {frozenset((frames[p.first], frames[p.second])) for p in geometry.collisionPairs}

    before = link_pairs()
    pin.removeCollisionPairs(engine.model, geometry, str(srdf_path), False)
    after = link_pairs()
    disabled = {frozenset(p) for p in [*srdf.adjacent_pairs(model), *model.designed_contacts]}
    assert before & disabled and not after & disabled
    assert after == before - disabled
    assert math.comb(15, 2) >= len(before) > len(after) > 0


@pytest.mark.parametrize("arm", ["right", "left"])
def test_with_the_real_meshes_no_enabled_pair_collides(tmp_path, arm):
    """At the neutral pose and at sampled poses, every pair of collision meshes in contact is
    one the SRDF disables (Adjacent, or Default: the rails in the forearm ring's slots)."""
    from meii_model.robot.meshes import write_meshes
    from tests.conftest import configuration

    model = MODELS[arm]
    path = urdf.write(model, tmp_path)[0]
    srdf_path = srdf.write(model, tmp_path)[0]
    write_meshes(model, tmp_path / "meshes")
    engine = pinocchio_engine.load(path)
    geometry = engine.collision_model()
    geometry.addAllCollisionPairs()
    pin.removeCollisionPairs(engine.model, geometry, str(srdf_path), False)
    data, geometry_data = engine.model.createData(), pin.GeometryData(geometry)
    poses = [model.default_q, configuration({"elbow_flexion": -1.2, "forearm_pronation": 0.8},
                                            (0.3, -0.2, 0.09))]  # fmt: skip
    for q in poses:
        pin.computeCollisions(engine.model, data, geometry, geometry_data,
                              engine.to_pinocchio(q), False)  # fmt: skip
        hits = [k for k, r in enumerate(geometry_data.collisionResults) if r.isCollision()]
        assert hits == [], [geometry.collisionPairs[k] for k in hits]
