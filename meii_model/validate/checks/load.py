"""Every file parses and every engine loads it; OpenSim logs nothing and drops nothing.

A file that fails to load is a failure naming the file (the other checks skip what depends
on it). OpenSim reports problems it tolerates (a missing mesh, a clamped default) only as
log warnings, so a clean build must load with an empty log; and it silently drops elements
it does not know (``<mass_centre>``), so the .osim must survive OpenSim's round trip
(``printToXML`` of the model already loaded, ``opensim_engine.reprint_differences``) value
for value, and the reprint must load again in OpenSim without a warning, close its loops at
the default pose and put the bodies where the original does.

An optional engine that is not installed (OpenSim, Pinocchio, MuJoCo) is a failed row of its
own, ``engine <name>: not installed``, naming the files it did not check and the ``pip
install`` that installs it: the rows it would have filled are absent, and a table without
them must not read as a pass.
"""

from __future__ import annotations

from meii_model.validate.context import Context, MissingEngine, first_line
from meii_model.validate.report import ENGINE_ELEMENT, CheckResult, Failure, count_check

GROUP = "load"
OPENSIM = "osim/opensim"
#: What each optional engine checks, for the message of its "not installed" row.
CHECKED_BY = {
    "opensim": "poses, closures (getQErr), the assembler, the log, the round trip and M(q), g(q)",
    "pinocchio": "poses, closures and M(q), g(q)",
    "mujoco": "poses, closures and M(q), g(q)",
}


def run(ctx: Context) -> list[CheckResult]:
    loaded = sorted(ctx.sources[k].label for k in ctx.sources)
    results = [
        count_check(
            "load: every file in every engine",
            GROUP,
            "failures",
            ctx.load_failures,
            {
                "loaded": loaded,
                "missing_engines": {k: v.as_dict() for k, v in sorted(ctx.missing.items())},
            },
        )  # fmt: skip
    ]
    results += [missing_engine(entry) for _, entry in sorted(ctx.missing.items())]
    if OPENSIM in ctx.engines:
        file = ctx.sources[OPENSIM].file
        lines = [line for line in ctx.engines[OPENSIM].log.splitlines() if line.strip()]
        failures = [Failure(file, "OpenSim log", f"{file}: OpenSim logged: {line.strip()}")
                    for line in lines]  # fmt: skip
        results.append(count_check(f"load: {file} OpenSim log", GROUP, "warnings", failures,
                                   {"log": lines}))  # fmt: skip
        results.append(round_trip(ctx, file))
    return results


def missing_engine(entry: MissingEngine) -> CheckResult:
    """A failed row for an engine that is not installed: what it did not check and how to
    install it."""
    files = ", ".join(sorted(entry.files))
    checks = CHECKED_BY.get(entry.engine, "its checks")
    message = (f"{files}: not checked in {entry.engine}, which is not installed ({checks} "
               f"with {entry.engine} did not run); install it with {entry.install}")  # fmt: skip
    return count_check(
        f"engine {entry.engine}: not installed ({entry.install})", GROUP, "missing",
        [Failure(files, ENGINE_ELEMENT + entry.engine, message)],
        {"engine": entry.engine, **entry.as_dict()},
    )  # fmt: skip


def round_trip(ctx: Context, file: str) -> CheckResult:
    """Every value of the .osim survives OpenSim's reading and printing, and the reprint loads
    again without a new warning, with the loops closed and the bodies where they were."""
    from meii_model.engines.opensim_engine import reprint_differences

    try:
        engine = ctx.engines[OPENSIM]
        differences = ctx.timed("opensim round trip", lambda: reprint_differences(engine))
    except Exception as exc:  # noqa: BLE001 - a file OpenSim cannot reprint fails
        differences = [f"OpenSim cannot read and print it: {first_line(exc)}"]
    failures = [Failure(file, text.split(":", 1)[0], f"{file}: {text}") for text in differences]
    return count_check(f"load: {file} round trip (printToXML, reload)", GROUP, "differences",
                       failures, {"differences": differences})  # fmt: skip


__all__ = ["run"]
