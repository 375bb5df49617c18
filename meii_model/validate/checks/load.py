"""Every file parses and every engine loads it; OpenSim logs nothing while loading.

A file that fails to load is a failure naming the file (the other checks skip what depends
on it). OpenSim reports problems it tolerates (a missing mesh, a clamped default) only as
log warnings, so a clean build must load with an empty log.
"""

from __future__ import annotations

from meii_model.validate.context import Context
from meii_model.validate.report import CheckResult, Failure, count_check

GROUP = "load"
OPENSIM = "osim/opensim"


def run(ctx: Context) -> list[CheckResult]:
    loaded = sorted(ctx.sources[k].label for k in ctx.sources)
    results = [
        count_check(
            "load: every file in every engine",
            GROUP,
            "failures",
            ctx.load_failures,
            {"loaded": loaded, "skipped": dict(sorted(ctx.skipped.items()))},
        )  # fmt: skip
    ]
    if OPENSIM in ctx.engines:
        file = ctx.sources[OPENSIM].file
        lines = [line for line in ctx.engines[OPENSIM].log.splitlines() if line.strip()]
        failures = [Failure(file, "OpenSim log", f"{file}: OpenSim logged: {line.strip()}")
                    for line in lines]  # fmt: skip
        results.append(count_check(f"load: {file} OpenSim log", GROUP, "warnings", failures,
                                   {"log": lines}))  # fmt: skip
    return results


__all__ = ["run"]
