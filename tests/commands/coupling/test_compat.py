"""Kinematic compatibility: exo driven with the arm passive, and the reverse."""

from __future__ import annotations

import numpy as np
import pytest

from meii_model.commands.coupling.compat import analyse, human_follows
from meii_model.commands.coupling.options import ROLES

#: OpenSim simulations and equilibrium sweeps: make test runs them, make test-fast does not.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def analyses(coupled_embedded, coupled_pose2sim):
    return {"embedded": analyse(coupled_embedded["right"].pair, count=3),
            "pose2sim": analyse(coupled_pose2sim["right"].pair, count=3)}  # fmt: skip


def test_an_arm_that_fits_follows_the_exo_as_the_mapping_says(analyses):
    report = analyses["embedded"]
    for direction, key in (("forward", "human_minus_mapped_exo"),
                           ("reverse", "mapped_exo_minus_human")):  # fmt: skip
        for role in ROLES:
            stats = report[direction][key][role]
            assert stats["worst_deg"] < 0.5, (direction, role, stats)
    assert report["forward"]["poses"] == 12


def test_the_fetched_arm_is_reported_with_its_misfit(analyses):
    report = analyses["pose2sim"]
    forward = report["forward"]["human_minus_mapped_exo"]
    # The elbow follows closely; the forearm stops at the human's range (0 .. 120 deg)
    # when the exo turns further, which shows as a large worst case.
    assert forward["elbow"]["rms_deg"] < 1.0
    assert forward["pro_sup"]["worst_deg"] > 10.0
    cuffs = report["forward"]["cuffs"]
    assert set(cuffs) == {"upper_arm", "forearm", "handle"}
    assert max(c["max_force_n"] for c in cuffs.values()) > 1.0


def test_the_cuff_load_grows_with_the_misalignment(coupled_pose2sim):
    pair = coupled_pose2sim["right"].pair
    start = pair.human_reference()
    reference = pair.exo_reference()
    _, small = human_follows(pair, reference, start)
    moved = reference.copy()
    moved[1] += np.radians(40.0)
    _, large = human_follows(pair, moved, start)
    assert sum(f for f, _ in small.values()) < sum(f for f, _ in large.values())
