"""Which configurations go through OpenSim's assembler."""

from __future__ import annotations

import json

import numpy as np

from meii_model.validate import tolerances
from meii_model.validate.checks.assembly import chosen, forward_condition
from meii_model.validate.sampling import sample_configurations


def test_the_subset_is_the_first_well_conditioned_configurations(builds):
    manifest = json.loads((builds["right"] / "manifest.json").read_text(encoding="utf-8"))
    q = sample_configurations(manifest, 60, 0)
    condition = forward_condition(q)
    subset = chosen(q)
    assert len(subset) == tolerances.ASSEMBLY_SAMPLES
    assert all(condition[k] <= tolerances.ASSEMBLY_MAX_CONDITION for k in subset)
    skipped = [k for k in range(subset[-1]) if k not in subset]
    assert all(condition[k] > tolerances.ASSEMBLY_MAX_CONDITION for k in skipped)
    # The condition grows toward the forward singularity: not every sample is kept.
    assert np.any(condition > tolerances.ASSEMBLY_MAX_CONDITION)
