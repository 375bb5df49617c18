"""OpenSim's own assembler, with the rails locked, reproduces our forward solution.

At every sampled configuration away from a forward singularity (:func:`chosen`; at most
``ASSEMBLY_SAMPLES`` of them, the first ones): lock every coordinate but the dependent ones
(q9-q11, q15-q17) at the sample's values, rails l1-l3 included, start the dependent ones
where our forward solver starts, the level wrist whose three rails equal the mean of the
given ones (:func:`level_wrist_start`), and let ``AssemblySolver`` close the loops. The
coordinates it finds must be the sample's, which came from our closed-form inverse
kinematics (``solve_rps``): two independent solutions of the same forward problem.

Away from a forward singularity means both (docs/validation.md, "The assembler's
configurations"):

- cond(psi_q') <= ``ASSEMBLY_MAX_CONDITION`` (Eq. 8, rails given): the assembler stops at a
  constraint error of ``ASSEMBLY_ACCURACY`` = 1e-10, which the forward problem amplifies by
  up to its condition number, so this bound keeps the error below ``ASSEMBLY``; and
- xc >= ``ASSEMBLY_MIN_XC``: at xc = 0 the working mode meets its mirror image, and within
  about 0.011 m of it OpenSim, from the level wrist, may close the loops in the other mode.

The row says how many configurations it assembled and how many the two filters skipped.
"""

from __future__ import annotations

import numpy as np

from meii_model.kinematics.rps import FORWARD, VARIABLE_INDEX, Status, psi_jacobian, solve_rps
from meii_model.kinematics.serial import COORDINATE_NAMES
from meii_model.kinematics.serial_map import rps_from_serial, serial_from_rps
from meii_model.validate import tolerances
from meii_model.validate.context import Context, first_line
from meii_model.validate.report import CheckResult, Failure

GROUP = "assembly"
OPENSIM = "osim/opensim"
RAILS = slice(11, 14)  # q12-q14
WRIST = slice(8, 17)  # q9-q17
XC = VARIABLE_INDEX["xc"]


def forward_condition(q: np.ndarray) -> np.ndarray:
    """cond(psi_q') (N,) of the forward problem (rails given) at configurations q (N, 18)."""
    qp = rps_from_serial(q[:, WRIST])
    return np.linalg.cond(psi_jacobian(qp, FORWARD))


def ring_xc(q: np.ndarray) -> np.ndarray:
    """xc (N,) m of the ring centre at configurations q (N, 18)."""
    return rps_from_serial(q[:, WRIST])[:, XC]


def near_singularity(q: np.ndarray) -> np.ndarray:
    """(N,) True where a configuration is too near a forward singularity for the check:
    cond(psi_q') above ``ASSEMBLY_MAX_CONDITION`` or xc below ``ASSEMBLY_MIN_XC``."""
    with np.errstate(invalid="ignore"):
        condition_ok = forward_condition(q) <= tolerances.ASSEMBLY_MAX_CONDITION
        xc_ok = ring_xc(q) >= tolerances.ASSEMBLY_MIN_XC
    return ~(condition_ok & xc_ok)


def chosen(q: np.ndarray) -> tuple[list[int], list[int]]:
    """(checked, skipped): the configurations the assembler checks, the first
    ``ASSEMBLY_SAMPLES`` of those away from a forward singularity, and every one skipped as
    near one (of all N)."""
    near = near_singularity(q)
    kept = np.flatnonzero(~near)
    return ([int(k) for k in kept[: tolerances.ASSEMBLY_SAMPLES]],
            [int(k) for k in np.flatnonzero(near)])  # fmt: skip


def level_wrist_start(rails: np.ndarray) -> np.ndarray:
    """q9-q17 (n, 9) where our forward solver starts for rails (n, 3): the level wrist whose
    three rails are the mean of the given ones (NaN where it has no solution)."""
    level = np.repeat(np.mean(rails, axis=1, keepdims=True), 3, axis=1)
    solution = solve_rps(level, given=FORWARD)
    start = serial_from_rps(solution.q)
    start[solution.status != Status.OK] = np.nan
    return start


def run(ctx: Context) -> list[CheckResult]:
    if OPENSIM not in ctx.engines:
        return []
    engine, source = ctx.engines[OPENSIM], ctx.sources[OPENSIM]
    subset, skipped = chosen(ctx.q)
    starts = level_wrist_start(ctx.q[subset, RAILS]) if subset else np.zeros((0, 9))
    failures, errors = [], []
    for k, start in zip(subset, starts, strict=True):
        guess = ctx.q[k].copy()
        guess[WRIST] = start
        q_k = tuple(map(float, ctx.q[k]))
        try:
            if not np.all(np.isfinite(start)):
                raise ValueError("our forward solver has no level wrist for the mean rail")
            found = engine.assemble_with_rails_locked(ctx.q[k, RAILS], guess)
        except Exception as exc:  # noqa: BLE001 - a failed assembly is the file's failure
            errors.append(np.inf)
            failures.append(Failure(
                file=source.file, element="AssemblySolver",
                message=f"{source.file} [opensim]: assembly with the rails locked, from the "
                f"level wrist, failed: {first_line(exc)}",
                configuration=k, q=q_k,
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
                configuration=k, q=q_k,
            ))  # fmt: skip
    n = len(ctx.q)
    return [
        CheckResult(
            f"assembly: {OPENSIM} rails locked ({len(subset)} of {n} configurations; "
            f"{len(skipped)} skipped near a singularity)",
            GROUP,
            float(max(errors, default=0.0)),
            tolerances.ASSEMBLY,
            "rad",
            tuple(failures),
            {
                "configurations": subset,
                "errors": errors,
                "skipped_near_singularity": skipped,
                "max_condition": tolerances.ASSEMBLY_MAX_CONDITION,
                "min_xc": tolerances.ASSEMBLY_MIN_XC,
                "cap": tolerances.ASSEMBLY_SAMPLES,
            },
            key=f"assembly-{OPENSIM.replace('/', '-')}-rails-locked",  # the name holds counts
        )  # fmt: skip
    ]


__all__ = ["chosen", "level_wrist_start", "near_singularity", "run"]
