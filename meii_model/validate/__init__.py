"""``meii-model validate``: proof that the files of a build agree.

:func:`validate_build` samples N seeded configurations across the range of motion
(:mod:`.sampling`), loads every file in every engine once (:mod:`.loading`) and runs the
checks (:mod:`.checks`): file hashes; loading; every Table 7 frame's pose in every pair of
sources (reference kinematics, URDF in yourdfpy / Pinocchio / MuJoCo, expanded xacro,
.osim in OpenSim); the loop closures; OpenSim's assembler with the rails locked; mass
properties against the paper and their physical validity; the mass matrix and gravity
force of every engine (and the model); coordinate names, limits,
defaults and roles; the friction OpenSim applies against the model's (Table 2); for a
left build, the mirror relation to the right arm; with an MJCF, the 1 s passive drop in
MuJoCo against OpenSim's; and, with a Moco-ready model, that Moco takes it and that it
agrees with the .osim (frames, closures, M, g, mass properties, forces).

Every tolerance and its reason: :mod:`.tolerances` and docs/validation.md.

May import every stage up to ``engines``; never ``commands``.
"""

from __future__ import annotations

import contextlib
import sys
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path

from meii_model.files.output import atomic_write
from meii_model.validate import confine, loading
from meii_model.validate.checks import (
    assembly,
    closures,
    coordinates,
    drop,
    dynamics,
    friction,
    hashes,
    inertia,
    load,
    mirror,
    mjcf,
    moco,
    poses,
)
from meii_model.validate.context import REFERENCE, Context, first_line
from meii_model.validate.report import (
    CheckResult,
    Failure,
    ValidationReport,
)
from meii_model.validate.sampling import sample_configurations
from meii_model.writers.build_folder import BuildFolder
from meii_model.writers.manifest import file_sha256

DEFAULT_SAMPLES = 200
CHECKS = {
    "load": load.run, "poses": poses.run, "closures": closures.run, "assembly": assembly.run,
    "inertia": inertia.run, "dynamics": dynamics.run, "coordinates": coordinates.run,
    "mjcf": mjcf.run, "friction": friction.run, "mirror": mirror.run, "drop": drop.run,
    "moco": moco.run,
}  # fmt: skip


class _NoBar:
    def update(self, n: int, current_item: str | None = None) -> None:
        del n, current_item


@contextlib.contextmanager
def progress_bar(length: int, enabled: bool) -> Iterator:
    """A click progress bar of ``length`` steps on stderr when ``enabled`` and stderr is a
    terminal; otherwise an object whose ``update`` draws nothing."""
    if not (enabled and sys.stderr.isatty()):  # a log file gets no half-drawn bar
        yield _NoBar()
        return
    import click

    with click.progressbar(
        length=length, label="validating", file=sys.stderr, show_eta=False,
        item_show_func=lambda item: item,
    ) as bar:  # fmt: skip
        yield bar


def _crashed(group: str, step: str, exc: BaseException) -> CheckResult:
    """A step that raised: a failure of the validation, not a crash of the command."""
    where = traceback.extract_tb(exc.__traceback__)[-1]
    message = (f"{step} could not run: {type(exc).__name__}: {first_line(exc)} "
               f"({Path(where.filename).name}:{where.lineno})")  # fmt: skip
    return CheckResult(f"{step}: could not run", group, float("inf"), 0.0, "",
                       (Failure("(validator)", step, message),))  # fmt: skip


#: The files each check needs engines for, when only some checks run (``validate_build``'s
#: ``checks``); a check not listed needs every engine.
CHECK_FILES = {"drop": ("mjcf", "osim"), "friction": ("osim",), "mjcf": ("mjcf",),
               "coordinates": ("osim",), "inertia": ("osim",)}  # fmt: skip
#: The checks that compare the poses every engine computes at the sampled configurations.
POSE_CHECKS = frozenset({"poses", "closures", "mirror"})


def _steps(ctx: Context, results: list[CheckResult],
           checks: tuple[str, ...] | None = None) -> list[tuple[str, Callable[[], None]]]:
    """The work, in order: hashes, parsing, engines, poses, then the checks (``checks``: only
    those, with only the engines and poses they need). A step that raises becomes a failed
    row, so that the report is always complete."""

    def guard(name: str, group: str, work: Callable[[], list[CheckResult] | None]):
        def step() -> None:
            try:
                results.extend(work() or [])
            except Exception as exc:  # noqa: BLE001 - reported as a failed check
                results.append(_crashed(group, name, exc))

        return (name, step)

    steps = [guard("check hashes", "hashes", lambda: hashes.run(ctx)),
             guard("parse files", "load", lambda: loading.parse_files(ctx))]  # fmt: skip
    specs = loading.engines_for(ctx)
    chosen = CHECKS if checks is None else {name: CHECKS[name] for name in checks}
    if checks is not None and all(name in CHECK_FILES for name in checks):
        roles = {role for name in checks for role in CHECK_FILES[name]}
        specs = [s for s in specs if s.role in roles]
    steps += [guard(f"load {s.key}", "load", lambda s=s: loading.load_engine(ctx, s))
              for s in specs]  # fmt: skip
    if checks is None or POSE_CHECKS.intersection(checks):
        keys = [REFERENCE] + [s.key for s in specs]
        steps += [guard(f"poses {k}", "poses", lambda k=k: loading.compute_poses(ctx, k))
                  for k in keys]  # fmt: skip
    steps += [
        guard(f"check {name}", name, lambda run=run: run(ctx)) for name, run in chosen.items()
    ]
    return steps


def validate_build(
    build_dir: str | Path,
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    progress: bool = False,
    json_path: str | Path | None = None,
    checks: tuple[str, ...] | None = None,
    drop_duration: float = drop.DURATION,
) -> ValidationReport:
    """Validate the build folder ``build_dir`` at ``samples`` seeded configurations.

    Writes ``validation.json`` (or ``json_path``) and returns the report; ``report.passed``
    says whether every check passed. ``progress`` shows a progress bar on stderr. Raises
    InputError only when ``build_dir`` is not a build or the arguments are invalid: a file
    that fails to load is a failure in the report. ``checks`` (names of :data:`CHECKS`) runs
    only those, with the engines they need (a library call; the command runs every check);
    ``drop_duration``: the passive drop's simulated seconds.
    """
    unknown = sorted(set(checks or ()) - set(CHECKS))
    if unknown:
        from meii_model.errors import InputError

        raise InputError(f"checks: unknown {', '.join(unknown)}; allowed: {', '.join(CHECKS)}")
    build_dir = Path(build_dir)
    folder = BuildFolder.open(build_dir)
    manifest = folder.manifest
    json_out = confine.check_build_files(build_dir, manifest, json_path)
    q = sample_configurations(manifest, int(samples), int(seed))
    ctx = Context(build_dir, manifest, q, files=folder.format_files,
                  drop_duration=float(drop_duration))  # fmt: skip
    try:
        ctx.expected = folder.model
    except Exception as exc:  # noqa: BLE001 - a manifest the model cannot be rebuilt from
        ctx.fail_load("manifest.json", f"manifest.json: cannot rebuild the model from its arm "
                      f"and subject: {first_line(exc)}")  # fmt: skip
    results: list[CheckResult] = []
    steps = _steps(ctx, results, None if checks is None else tuple(checks))
    with progress_bar(len(steps), progress) as bar:
        for name, step in steps:
            ctx.timed(name, step)
            bar.update(1, current_item=name)
    report = ValidationReport(
        build_dir=build_dir, arm=ctx.arm, robot_name=ctx.robot_name, samples=int(samples),
        seed=int(seed), configurations=q, checks=tuple(results), timings=dict(ctx.timings),
        json_path=json_out,
        missing_engines={name: entry.install for name, entry in ctx.missing.items()},
        manifest_sha256=file_sha256(folder.manifest_path),
    )  # fmt: skip
    _write(report, manifest)
    return report


def _write(report: ValidationReport, report_manifest: dict) -> None:
    """By :func:`meii_model.files.output.atomic_write`: never through a symbolic link, never over
    one of the build's files, never half-written."""
    inputs = confine.build_inputs(report.build_dir, report_manifest)
    atomic_write(report.json_path, report.to_bytes(), "--json", inputs=inputs)


__all__ = ["CheckResult", "Failure", "ValidationReport", "progress_bar", "validate_build"]
