"""Every file parses and every engine loads it; OpenSim logs nothing and drops nothing.

A file that fails to load is a failure naming the file (the other checks skip what depends
on it). OpenSim reports problems it tolerates (a missing mesh, a clamped default) only as
log warnings, so a clean build must load with an empty log; and it silently drops elements
it does not know (``<mass_centre>``), so the .osim must survive OpenSim's round trip
(``printToXML``) value for value (``opensim_engine.reprint_differences``).
"""

from __future__ import annotations

from meii_model.validate.context import Context, first_line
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
        results.append(round_trip(ctx, file))
    return results


def round_trip(ctx: Context, file: str) -> CheckResult:
    """Every value of the .osim survives OpenSim's reading and printing."""
    from meii_model.engines.opensim_engine import reprint_differences

    try:
        differences = ctx.timed("opensim round trip", lambda: reprint_differences(ctx.path("osim")))
    except Exception as exc:  # noqa: BLE001 - a file OpenSim cannot reprint fails
        differences = [f"OpenSim cannot read and print it: {first_line(exc)}"]
    failures = [Failure(file, text.split(":", 1)[0], f"{file}: {text}") for text in differences]
    return count_check(f"load: {file} round trip (printToXML)", GROUP, "differences",
                       failures, {"differences": differences})  # fmt: skip


__all__ = ["run"]
