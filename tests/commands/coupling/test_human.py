"""Reading a human model: the screw-based motion of the arm is OpenSim's."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.commands.coupling.human import read_human
from meii_model.commands.coupling.options import ROLES
from meii_model.engines.opensim_engine import opensim_module
from tests.commands.coupling.conftest import SIMPLE, human_model


def _opensim_poses(path, human, angles):
    osim = opensim_module()
    model = osim.Model(str(path))
    for role, value in angles.items():
        coord = model.getCoordinateSet().get(human.coordinates[role].name)
        coord.setDefaultValue(value)
    for info in human.coordinates.values():
        model.getCoordinateSet().get(info.name).setDefaultLocked(False)
    for name, value in {"arm_flex_r": 0.0, "arm_add_r": 0.0, "arm_rot_r": 0.0}.items():
        model.getCoordinateSet().get(name).setDefaultValue(value)
    state = model.initSystem()
    out = {}
    for segment, body in human.bodies.items():
        t = model.getBodySet().get(body).getTransformInGround(state)
        pose = np.eye(4)
        pose[:3, :3] = [[t.R().get(r, c) for c in range(3)] for r in range(3)]
        pose[:3, 3] = t.p().to_numpy()
        out[segment] = pose
    return out


_HUMAN = {}


@settings(max_examples=4, deadline=None)
@given(st.lists(st.floats(-0.3, 0.3), min_size=4, max_size=4))
def test_the_arm_moves_by_its_screws_as_opensim_moves_it(deltas):
    path = human_model(SIMPLE)
    if "h" not in _HUMAN:
        _HUMAN["h"] = read_human(path, "right")
    human = _HUMAN["h"]
    change = dict(zip(ROLES, deltas, strict=True))
    angles = {role: human.coordinates[role].reference + change[role] for role in ROLES}
    info = human.coordinates
    for role in ROLES:  # keep within the model's range
        angles[role] = min(max(angles[role], info[role].lower), info[role].upper)
        change[role] = angles[role] - info[role].reference
    ours = human.body_poses(change)
    theirs = _opensim_poses(path, human, angles)
    for segment in ("forearm", "radius", "hand"):
        assert np.allclose(ours[segment], theirs[segment], atol=1e-9), segment
