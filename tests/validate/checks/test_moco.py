"""The Moco-ready model in validation (meii_model.validate.checks.moco) and in OpenSim.

A build of examples/subject.toml (every passive setting away from 0) with the .osim and the
Moco-ready model: Moco's own MocoStudy takes the Moco model and refuses the .osim, and every
comparison with the .osim passes; each tamper of the Moco model fails its own row.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from meii_model.validate.context import Context
from tests.validate.tamper import edit_xml, shift

MOCO = "meii_exo_moco.osim"
SAMPLES = 8


@pytest.fixture(scope="module")
def moco_folder(moco_build):
    return moco_build


@pytest.fixture(scope="module")
def context(moco_folder) -> Context:
    """The clean build's validation context with the .osim loaded in OpenSim."""
    from meii_model.validate import loading
    from meii_model.validate.sampling import sample_configurations
    from meii_model.writers.build_folder import BuildFolder

    folder = BuildFolder.open(moco_folder)
    ctx = Context(moco_folder, folder.manifest, sample_configurations(folder.manifest, SAMPLES, 0),
                  files=folder.format_files)  # fmt: skip
    ctx.expected = folder.model
    loading.parse_files(ctx)
    loading.load_engine(ctx, next(s for s in loading.ENGINES if s.key == "osim/opensim"))
    return ctx


def run_on(context: Context, folder) -> dict:
    """The moco rows for the Moco model in ``folder``, the rest of the context the clean
    build's: row id -> CheckResult."""
    from meii_model.validate.checks import moco

    ctx = Context(folder, context.manifest, context.q, files=context.files, trees=context.trees,
                  engines=context.engines, expected=context.expected)  # fmt: skip
    return {row.id: row for row in moco.run(ctx)}


def test_a_plain_moco_study_takes_the_moco_model_and_refuses_the_osim(moco_folder):
    from meii_model.engines.opensim_moco import moco_refusal

    assert moco_refusal(moco_folder / MOCO) is None
    assert "is locked, but Moco does not support locked coordinates" in moco_refusal(
        moco_folder / "meii_exo.osim")  # fmt: skip


def test_every_comparison_with_the_osim_and_the_model_passes(context, moco_folder):
    rows = run_on(context, moco_folder)
    assert len(rows) == 12 and all(r.passed for r in rows.values()), [
        r.failures[0].message for r in rows.values() if not r.passed]  # fmt: skip
    frames = rows["moco-frames-position-meii-exo-osim-vs-meii-exo-moco-osim"]
    assert frames.worst <= 1e-12  # the same bodies where the .osim puts them
    assert rows["moco-m-q-meii-exo-osim-vs-meii-exo-moco-osim"].worst <= 1e-12


def test_the_measured_weld_transforms_are_the_written_ones(moco_folder):
    """OpenSim's own pose of the .osim's passive joints (what the coupled study welds at) is
    the transform the writer evaluates from the XML."""
    from lxml import etree

    from meii_model.engines.opensim_moco import joint_transforms
    from meii_model.writers.moco import joint_transform, locked_coordinates

    measured = joint_transforms(moco_folder / "meii_exo.osim")
    model = etree.parse(str(moco_folder / "meii_exo.osim")).getroot().find("Model")
    locked = locked_coordinates(model)
    for joint in model.find("JointSet/objects"):
        names = [c.get("name") for c in joint.iter("Coordinate")]
        if names and all(n in locked for n in names):
            written = joint_transform(joint, {n: locked[n] for n in names})
            assert np.allclose(measured[joint.get("name")], written, atol=1e-12), joint.get("name")


TAMPERS = {
    "weld moved 0.1 mm": ("//WeldJoint[@name='slide_height']//translation", shift(None, 1, 1e-4),
                          ["moco-frames-position-reference-vs-meii-exo-moco-osim",
                           "moco-frames-position-meii-exo-osim-vs-meii-exo-moco-osim"]),
    "forearm 1 g heavier": ("//Body[@name='forearm']/mass", shift(None, 0, 1e-3),
                            ["moco-mass-properties-model-vs-meii-exo-moco-osim",
                             "moco-m-q-meii-exo-osim-vs-meii-exo-moco-osim"]),
    "rail limit doubled": ("//CoordinateActuator[@name='rail2_translation_actuator']/max_control",
                           shift(None, 0, 1.0),
                           ["moco-forces-constraints-and-actuator-limits-meii-exo-moco-osim"]),
    "elbow locked": ("//Coordinate[@name='elbow_flexion']/locked",
                     lambda e: setattr(e, "text", "true"),
                     ["moco-meii-exo-moco-osim-in-a-plain-mocostudy"]),
    "elbow friction lost": ("//ExpressionBasedCoordinateForce[@name='elbow_flexion_friction']",
                            lambda e: e.getparent().remove(e),
                            ["moco-forces-constraints-and-actuator-limits-meii-exo-moco-osim"]),
}  # fmt: skip


@pytest.mark.parametrize("name", list(TAMPERS))
def test_a_tampered_moco_model_fails_its_row(name, context, moco_folder, tmp_path):
    xpath, change, failing = TAMPERS[name]
    folder = tmp_path / "tampered"
    folder.mkdir()
    shutil.copy(moco_folder / MOCO, folder / MOCO)
    (folder / "meshes").symlink_to(moco_folder / "meshes")
    edit_xml(folder / MOCO, xpath, change)
    rows = run_on(context, folder)
    assert {k for k, r in rows.items() if not r.passed} >= set(failing), name
    if name == "elbow locked":
        message = rows[failing[0]].failures[0].message
        assert "Moco refuses it" in message and "elbow_flexion" in message
