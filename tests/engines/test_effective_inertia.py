"""The effective inertias at neutral, from the written files in the real engines.

Pinocchio's M(q) of the URDF and OpenSim's of the ``.osim`` (the open tree, 18 x 18), at the
model's neutral pose, mapped onto the closed chain by the velocity map
(``kinematics.velocities``: J^T M J, the other independent velocities zero). Errata item 18
(docs/errata.md) quotes what the COM tensors give about the
forearm, wrist flexion and wrist deviation; Table 2's identified values include the motors.

``pytest -s -k errata_table`` prints the table of docs/errata.md item 18.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from meii_model.kinematics.velocities import INDEPENDENT, reduced_mass_matrix
from meii_model.params import GRAVITY, MASS_PROPERTIES, TABLE2
from meii_model.robot.model import Inertial, build_model
from meii_model.validate.checks.dynamics import model_dynamics
from meii_model.writers import osim, urdf
from tests.conftest import REPO

pytest.importorskip("pinocchio")
pytest.importorskip("opensim")
from meii_model.engines import opensim_engine, pinocchio_engine  # noqa: E402

RIGHT = build_model("right")
#: Table 2's rows and the independent velocity each is about.
DIRECTIONS = {"elbow": "elbow_flexion", "forearm": "forearm_pronation",
              "wrist_flexion": "alpha", "wrist_deviation": "beta"}  # fmt: skip
#: Errata 18: the model's effective inertias at neutral with the COM tensors (kg m^2).
ERRATA_18 = {"forearm": 0.0249, "wrist_flexion": 0.00201, "wrist_deviation": 0.00318}
RELATIVE = 0.02


def effective_inertias(mass: np.ndarray, q: np.ndarray) -> dict[str, float]:
    """Table 2 row -> the diagonal of J^T M J about its direction (kg m^2)."""
    reduced = reduced_mass_matrix(mass, q)[0]
    return {row: float(reduced[i, i]) for row, name in DIRECTIONS.items()
            for i in [INDEPENDENT.index(name)]}  # fmt: skip


@pytest.fixture(scope="module")
def engine_inertias(tmp_path_factory) -> dict[str, dict[str, float]]:
    """engine -> effective inertias from its file, written by the writers of the build."""
    folder = tmp_path_factory.mktemp("effective_inertia")
    (urdf_path,) = urdf.write(RIGHT, folder)[:1]
    (osim_path,) = osim.write(RIGHT, folder)
    q = RIGHT.default_q
    pin_mass, _ = pinocchio_engine.load(urdf_path).dynamics(q[None], GRAVITY)
    osim_mass, _ = opensim_engine.load(osim_path).dynamics(q[None])
    return {"pinocchio": effective_inertias(pin_mass, q),
            "opensim": effective_inertias(osim_mass, q)}  # fmt: skip


@pytest.mark.parametrize("engine", ["pinocchio", "opensim"])
@pytest.mark.parametrize("row", sorted(ERRATA_18))
def test_effective_inertia_at_neutral_is_errata_18s(engine_inertias, engine, row):
    assert engine_inertias[engine][row] == pytest.approx(ERRATA_18[row], rel=RELATIVE)


def _printed_tensor_model():
    """The right arm as it was built before the correction: each printed matrix taken as
    the tensor about the COM."""
    bodies = tuple(
        dataclasses.replace(b, inertial=Inertial(b.inertial.mass, b.inertial.com,
                                                 MASS_PROPERTIES[b.frame].printed_inertia))
        if b.inertial is not None else b
        for b in RIGHT.bodies
    )  # fmt: skip
    return dataclasses.replace(RIGHT, bodies=bodies)


def errata_table(engine_inertias) -> list[str]:
    """The rows of docs/errata.md item 18's table, 3 significant digits."""
    q = RIGHT.default_q
    before = effective_inertias(model_dynamics(_printed_tensor_model(), q)[0], q)
    rows = []
    for row in DIRECTIONS:
        engines = {f"{v[row]:.3g}" for v in engine_inertias.values()}
        assert len(engines) == 1, (row, engine_inertias)  # Pinocchio and OpenSim agree
        rows.append(f"| {row.replace('_', ' ')} | {before[row]:.3g} | {engines.pop()} | "
                    f"{TABLE2[row].inertia!r} |")  # fmt: skip
    return rows


def test_the_errata_table_is_what_the_code_computes(engine_inertias):
    rows = errata_table(engine_inertias)
    print("\n".join(rows))
    text = (REPO / "docs" / "errata.md").read_text(encoding="utf-8")
    missing = [row for row in rows if row not in text.splitlines()]
    assert not missing, missing
