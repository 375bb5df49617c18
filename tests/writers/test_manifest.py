"""The model a manifest was written from: ``model_from_manifest`` (writers/manifest.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meii_model.errors import InputError
from meii_model.robot.model import build_model
from meii_model.robot.subject import SubjectSettings, neutral_xc
from meii_model.writers.manifest import manifest_dict, model_from_manifest

SUBJECT = SubjectSettings(cart_x=0.3, slide_height=0.2, shoulder_abduction=math.radians(20.0),
                          elbow_flexion=math.radians(-40.0), wrist_flexion=0.1)  # fmt: skip


@pytest.fixture(scope="module")
def manifests(tmp_path_factory):
    out = tmp_path_factory.mktemp("manifest")
    return {arm: manifest_dict(build_model(arm, SUBJECT), out, files=[])
            for arm in ("right", "left")}  # fmt: skip


@pytest.mark.parametrize("arm", ["right", "left"])
def test_the_model_is_rebuilt_from_the_arm_and_the_subject(manifests, arm):
    model = model_from_manifest(manifests[arm])
    expected = build_model(arm, SUBJECT)
    assert (model.arm, model.robot_name) == (arm, expected.robot_name)
    assert model.subject.xc == neutral_xc(SUBJECT)  # the manifest resolves xc
    np.testing.assert_array_equal(model.default_q, expected.default_q)
    q = expected.default_q[None]
    for body, pose in expected.link_poses(q).items():
        np.testing.assert_array_equal(model.link_poses(q)[body], pose, err_msg=body)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["subject"].update(knee=0.1), "unknown key 'knee'"),
        (lambda d: d["subject"].pop("counterweight"), "missing key 'counterweight'"),
        (lambda d: d["subject"].update(cart_x="0.3"), "cart_x = '0.3' is not a number"),
        (lambda d: d.update(subject=[1, 2]), "subject is not an object"),
        (lambda d: d.update(arm="both"), "arm = 'both': allowed values are right, left"),
        (lambda d: d.pop("arm"), "arm = None"),
    ],
)
def test_a_manifest_the_model_cannot_come_from_is_an_input_error(manifests, change, message):
    data = {**manifests["right"], "subject": dict(manifests["right"]["subject"])}
    change(data)
    with pytest.raises(InputError, match=message):
        model_from_manifest(data)


def test_the_manifest_records_the_xc_the_model_uses_with_a_custom_neutral_rail(tmp_path):
    """The neutral xc comes from the model's own parameters, not from the defaults: with the
    rails' neutral setting at 0.1 m the model's rails sit at 0.1 m and the manifest's xc is
    the one those rails give."""
    from dataclasses import replace

    from meii_model.kinematics.rps import neutral_pose
    from meii_model.params import DEFAULT

    params = replace(DEFAULT, solver=replace(DEFAULT.solver, neutral_rail=0.1))
    model = build_model("right", SubjectSettings(), params)
    for i in (1, 2, 3):
        assert model.coordinate(f"rail{i}_translation").default == pytest.approx(0.1, abs=1e-12)
    recorded = manifest_dict(model, tmp_path, files=[])["subject"]["xc"]
    assert recorded == pytest.approx(float(neutral_pose(params)[9]), abs=1e-12)
    assert abs(recorded - neutral_xc(model.subject)) > 1e-3  # the default rails give another
