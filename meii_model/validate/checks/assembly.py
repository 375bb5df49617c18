"""OpenSim's own assembler, with the rails locked, reproduces our forward solution.

For the first ``ASSEMBLY_SAMPLES`` configurations whose forward problem is well
conditioned (cond(psi_q') <= ``ASSEMBLY_MAX_CONDITION``, Eq. 8 with the rails given): lock
every coordinate but the dependent ones (q9-q11, q15-q17) at the sample's values, rails
l1-l3 included, start the dependent ones from the file's default pose (the neutral wrist,
far from most samples) and let ``AssemblySolver`` close the loops. The coordinates it finds
must be the sample's, which came from our closed-form inverse kinematics (``solve_rps``):
two independent solutions of the same forward problem.
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.rps import FORWARD, psi_jacobian
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.kinematics.serial_map import rps_from_serial
from meii_model.validate import tolerances
from meii_model.validate.context import Context, first_line
from meii_model.validate.report import CheckResult, Failure

GROUP = "assembly"
OPENSIM = "osim/opensim"
RAILS = slice(11, 14)  # q12-q14
DEPENDENT = [8, 9, 10, 14, 15, 16]  # q9-q11, q15-q17


def forward_condition(q: np.ndarray) -> np.ndarray:
    """cond(psi_q') (N,) of the forward problem (rails given) at configurations q (N, 18)."""
    qp = rps_from_serial(q[:, 8:17])
    return np.linalg.cond(psi_jacobian(qp, FORWARD))


def chosen(q: np.ndarray) -> list[int]:
    """The configurations the assembler checks: the first well-conditioned ones."""
    good = np.nonzero(forward_condition(q) <= tolerances.ASSEMBLY_MAX_CONDITION)[0]
    return [int(k) for k in good[: tolerances.ASSEMBLY_SAMPLES]]


def run(ctx: Context) -> list[CheckResult]:
    if OPENSIM not in ctx.engines:
        return []
    engine, source = ctx.engines[OPENSIM], ctx.sources[OPENSIM]
    subset = chosen(ctx.q)
    count = len(subset)
    failures, errors = [], []
    for k in subset:
        guess = ctx.q[k].copy()
        guess[DEPENDENT] = np.asarray(engine.default_q)[DEPENDENT]
        try:
            found = engine.assemble_with_rails_locked(ctx.q[k, RAILS], guess)
        except Exception as exc:  # noqa: BLE001 - a failed assembly is the file's failure
            errors.append(np.inf)
            failures.append(Failure(
                file=source.file, element="AssemblySolver",
                message=f"{source.file} [opensim]: assembly with the rails locked failed: "
                f"{first_line(exc)}",
                configuration=k, q=tuple(map(float, ctx.q[k])),
            ))  # fmt: skip
            continue
        diff = np.abs(found - ctx.q[k])
        diff = np.where(np.isnan(diff), np.inf, diff)
        errors.append(float(diff.max()))
        if diff.max() > tolerances.ASSEMBLY:
            worst = int(np.argmax(diff))
            failures.append(Failure(
                file=source.file, element=f"coordinate {COORDINATE_NAMES[worst]}",
                message=f"{source.file} [opensim]: AssemblySolver with the rails locked puts "
                f"{COORDINATE_NAMES[worst]} (q{worst + 1}) at {found[worst]:.12g}; our forward "
                f"solution has {ctx.q[k, worst]:.12g} (off by {diff[worst]:.3e} > "
                f"{tolerances.ASSEMBLY:g})",
                configuration=k, q=tuple(map(float, ctx.q[k])),
            ))  # fmt: skip
    return [
        CheckResult(
            f"assembly: {OPENSIM} rails locked ({count} configurations)",
            GROUP,
            float(max(errors, default=0.0)),
            tolerances.ASSEMBLY,
            "rad",
            tuple(failures),
            {
                "configurations": subset,
                "errors": errors,
                "max_condition": tolerances.ASSEMBLY_MAX_CONDITION,
            },
        )  # fmt: skip
    ]


__all__ = ["run"]
