"""Which configurations go through OpenSim's assembler, and from where it starts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from meii_model.kinematics.rps import FORWARD, VARIABLE_INDEX, solve_rps
from meii_model.kinematics.serial_map import rps_from_serial, serial_from_rps
from meii_model.validate import tolerances
from meii_model.validate.checks.assembly import (
    RAILS,
    chosen,
    forward_condition,
    level_wrist_start,
    near_singularity,
    ring_xc,
)
from meii_model.validate.sampling import sample_configurations


def _samples(builds, n: int, seed: int = 0) -> np.ndarray:
    manifest = json.loads((builds["right"] / "manifest.json").read_text(encoding="utf-8"))
    return sample_configurations(manifest, n, seed)


def test_every_configuration_away_from_a_singularity_is_checked(builds):
    """Below the cap, every sample goes through the assembler but those near a forward
    singularity, and the skipped ones are exactly those: nothing else is left out."""
    q = _samples(builds, 60)
    subset, skipped = chosen(q)
    assert sorted(subset + skipped) == list(range(60))
    condition, xc = forward_condition(q), ring_xc(q)
    near = (condition > tolerances.ASSEMBLY_MAX_CONDITION) | (xc < tolerances.ASSEMBLY_MIN_XC)
    assert skipped == list(np.flatnonzero(near))
    assert 0 < len(skipped) < 15  # about 11% of the samples
    np.testing.assert_array_equal(near_singularity(q), near)


def test_the_subset_scales_with_n_up_to_the_cap(builds):
    """At N = 300 the first ASSEMBLY_SAMPLES of the configurations away from a singularity:
    the count grows with N until the cap (100), the skipped ones are counted over all N."""
    q = _samples(builds, 300)
    subset, skipped = chosen(q)
    kept = [k for k in range(300) if k not in skipped]
    assert len(subset) == tolerances.ASSEMBLY_SAMPLES == 100
    assert subset == kept[:100]
    assert len(kept) > 100  # the cap is what limits it
    assert len(chosen(q[:40])[0]) == 40 - len(chosen(q[:40])[1])


def test_the_condition_bound_is_the_tolerance_over_the_accuracy():
    from meii_model.engines.opensim_engine import ASSEMBLY_ACCURACY

    bound = tolerances.ASSEMBLY_MAX_CONDITION * ASSEMBLY_ACCURACY
    assert bound == pytest.approx(tolerances.ASSEMBLY, rel=1e-12)


def test_the_start_is_the_level_wrist_with_the_mean_rail(builds):
    """Where our forward solver starts: alpha = beta = 0 and l1 = l2 = l3 = the mean."""
    q = _samples(builds, 8)
    rails = q[:, RAILS]
    start = level_wrist_start(rails)
    qp = rps_from_serial(start)
    for name in ("alpha", "beta"):
        np.testing.assert_allclose(qp[:, VARIABLE_INDEX[name]], 0.0, rtol=0, atol=1e-12)
    for i in range(3):
        np.testing.assert_allclose(start[:, 3 + i], rails.mean(axis=1), rtol=0, atol=1e-15)
    expected = serial_from_rps(solve_rps(np.full((1, 3), rails[0].mean()), given=FORWARD).q)[0]
    np.testing.assert_array_equal(start[0], expected)


def test_near_xc_0_the_assembler_can_land_in_the_other_mode(builds):
    """Why ASSEMBLY_MIN_XC is there: a sample with xc = 4 mm and a condition of 719, well
    inside ASSEMBLY_MAX_CONDITION, from the level wrist OpenSim closes the loops 0.18 rad away
    from the working mode, in the mirror-image mode that meets it at xc = 0."""
    pytest.importorskip("opensim")
    from meii_model.engines import opensim_engine

    q = _samples(builds, 1000, seed=1)[269]
    assert forward_condition(q[None])[0] < tolerances.ASSEMBLY_MAX_CONDITION
    assert 0 < ring_xc(q[None])[0] < 0.005
    assert near_singularity(q[None])[0]
    engine = opensim_engine.load(builds["right"] / "meii_exo.osim")
    guess = q.copy()
    guess[8:17] = level_wrist_start(q[None, RAILS])[0]
    found = engine.assemble_with_rails_locked(q[RAILS], guess)
    assert np.max(np.abs(engine.constraint_errors(found))) < 1e-10  # the loops are closed
    assert np.max(np.abs(found - q)) > 0.1  # ... in the other mode
