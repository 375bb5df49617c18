"""The 1 s passive drop from the neutral pose: MuJoCo (the MJCF) against OpenSim (the .osim).

Both start from the subject's neutral pose at rest, with the actuators off and every force
their files hold on (gravity, the stops, friction), and run :data:`DURATION` s
(``Context.drop_duration``):

- MuJoCo with the file's own solver options (``mjcf_engine.MjcfEngine.drop``): every loop
  gap (and the wrist body's weld) stays within ``tolerances.DROP_GAP``; the five actuated
  coordinates stay within their ranges (the stops) to ``tolerances.STOP_LENGTH`` /
  ``STOP_ANGLE``; MuJoCo raises no warning.
- OpenSim's constrained forward simulation (``Manager``, :data:`OPENSIM_INTEGRATOR` at
  :data:`OPENSIM_ACCURACY`), sampled every :data:`INTERVAL` s: the actuated coordinates of
  the two agree within ``tolerances.DROP_LENGTH`` / ``DROP_ANGLE``. A .osim without a stop
  force on each actuated coordinate (``<coordinate>_stop``) cannot follow MuJoCo past a
  stop, nor hold the forces of a file made for it: the comparison is then of the drop
  without friction in either (every force of the .osim off, MuJoCo's damping and
  frictionloss off), up to where the first coordinate of either run reaches its range, and
  the row says so.

The two files hold the same laws (Table 2's ramp-smoothed static friction, the one-sided
stops: ``robot.physics``), so the two engines agree to their integration errors (measured,
docs/mujoco.md); the tolerances bound the disagreement of two correct simulations.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np

from meii_model.kinematics.serial import ACTUATED, COORDINATE_NAMES, REVOLUTE
from meii_model.validate import tolerances
from meii_model.validate.context import Context
from meii_model.validate.report import CheckResult, Failure, count_check

GROUP = "drop"
MJCF = "mjcf/mujoco"
OPENSIM = "osim/opensim"
DURATION = 1.0
INTERVAL = 0.01
#: OpenSim's integrator for the comparison: the stops (K = 20000) and the ramp of the static
#: friction (v0 = 0.01) make the drop stiff, and a wrist that falls far (the default subject's
#: tilts to 83 deg, near the forward singularity) stiffer still: the implicit CPodes at 1e-5
#: takes 2.6 s where RungeKuttaMerson at 1e-6 takes 41 s, and follows it within 0.003 mm and
#: 0.0004 deg (examples/subject.toml and the default subject; measured, docs/mujoco.md).
OPENSIM_INTEGRATOR = "CPodes"
OPENSIM_ACCURACY = 1e-5
#: Should CPodes give up (its corrector can fail on a hard impact), the drop is run again with
#: RungeKutta2 at 1e-3 (within 0.006 mm of the reference, as costly as CPodes near neutral and
#: ten times more where the wrist falls far); the row names the integrator that ran.
FALLBACK_INTEGRATOR = "RungeKutta2"
FALLBACK_ACCURACY = 1e-3
#: The classes a stop force (``<coordinate>_stop``) may have: the writer's one-sided
#: ExpressionBasedCoordinateForce, or an older file's CoordinateLimitForce.
STOP_FORCES = ("ExpressionBasedCoordinateForce", "CoordinateLimitForce")


#: OpenSim drops already run in this process, by the .osim's bytes (SHA-256) and the run's
#: settings: the same file gives the same drop, and a validation of a copy whose .osim is
#: unchanged need not integrate it again (about 1 s each with the stops).
_DROPS: dict[tuple, tuple] = {}


#: MuJoCo drops already run in this process, by the compiled model (its MJB bytes: the file,
#: its meshes and every option as MuJoCo holds them) and the run's settings: 4000 steps of
#: RK4 at 0.25 ms each time otherwise.
_MUJOCO_DROPS: dict[tuple, object] = {}


def cached_mujoco_drop(engine, duration: float = DURATION, friction: bool = True):
    """``engine.drop(duration, friction=friction)`` (``mjcf_engine.MjcfEngine.drop``), once
    per compiled model and settings."""
    key = (engine.digest(), duration, friction)
    if key not in _MUJOCO_DROPS:
        _MUJOCO_DROPS[key] = engine.drop(duration, friction=friction)
    return _MUJOCO_DROPS[key]


def cached_opensim_drop(path, stops_needed=(), duration: float = DURATION):
    """:func:`opensim_drop` of the file at ``path``, once per content and settings."""
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    key = (digest, duration, INTERVAL, OPENSIM_ACCURACY, OPENSIM_INTEGRATOR,
           tuple((c.name, c.lower, c.upper) for c in stops_needed))  # fmt: skip
    if key not in _DROPS:
        try:
            _DROPS[key] = (*opensim_drop(path, duration, stops_needed=stops_needed),
                           OPENSIM_INTEGRATOR)  # fmt: skip
        except RuntimeError:  # CPodes gave up: the explicit fallback goes through
            _DROPS[key] = (*opensim_drop(path, duration, accuracy=FALLBACK_ACCURACY,
                                         stops_needed=stops_needed,
                                         integrator=FALLBACK_INTEGRATOR),
                           FALLBACK_INTEGRATOR)  # fmt: skip
    times, q, stops, wall, integrator = _DROPS[key]
    return times.copy(), q.copy(), set(stops), wall, integrator


def opensim_drop(path, duration: float = DURATION, interval: float = INTERVAL,
                 accuracy: float = OPENSIM_ACCURACY, stops_needed=(),
                 integrator: str = OPENSIM_INTEGRATOR):  # fmt: skip
    """OpenSim's passive forward simulation of the file from its default pose: times (T,),
    q1..q18 (T, 18), the coordinates with a stop force, and the wall time (s).

    ``stops_needed``: coordinate specs; when one of them has no stop force in the file, every
    force is switched off and the run ends at the first sample where one of them leaves its
    range (the file cannot go on from there). A failed integration raises RuntimeError."""
    from meii_model.engines.opensim_engine import captured_log, opensim_module

    osim = opensim_module()
    with captured_log():
        model = osim.Model(str(path))
        state = model.initSystem()
        forces = model.getForceSet()
        stops = set()
        for c in stops_needed:
            name = f"{c.name}_stop"
            if forces.contains(name) and forces.get(name).getConcreteClassName() in STOP_FORCES:
                stops.add(c.name)
        unstopped = [c for c in stops_needed if c.name not in stops]
        if unstopped:
            for i in range(forces.getSize()):
                forces.get(i).set_appliesForce(False)
            state = model.initSystem()
        coordinates = [model.getCoordinateSet().get(name) for name in COORDINATE_NAMES]
        manager = osim.Manager(model)
        manager.setIntegratorMethod(getattr(osim.Manager, f"IntegratorMethod_{integrator}"))
        manager.setIntegratorAccuracy(accuracy)
        state.setTime(0.0)
        manager.initialize(state)
        times = np.arange(0.0, duration + interval / 2, interval)
        rows, start = [], time.perf_counter()
        for t in times:
            if t > 0:
                state = manager.integrate(float(t))
            rows.append([c.getValue(state) for c in coordinates])
            if any(not c.lower <= rows[-1][c.q - 1] <= c.upper for c in unstopped):
                break
        wall = time.perf_counter() - start
    return times[: len(rows)], np.array(rows), stops, wall


def _actuated(ctx: Context):
    return [c for c in ctx.expected.coordinates if c.role == ACTUATED]


def _tolerance(kind: str, angle: float, length: float) -> float:
    return angle if kind == REVOLUTE else length


def mujoco_rows(ctx: Context, drop) -> list[CheckResult]:
    """The loop gap, the stops and the warnings of MuJoCo's drop."""
    source = ctx.sources[MJCF]
    gap = float(np.max(drop.gap))
    k = int(np.argmax(drop.gap))
    duration = ctx.drop_duration
    failures = () if gap <= tolerances.DROP_GAP else (Failure(
        source.file, "equality (connect, weld)",
        f"{source.file} [mujoco]: a {duration:g} s passive drop opens a loop by {gap:.3e} m > "
        f"{tolerances.DROP_GAP:g} m (at t = {drop.time[k]:.3f} s)",
    ),)  # fmt: skip
    rows = [CheckResult(f"drop: {MJCF} loop gap over {duration:g} s", GROUP, gap,
                        tolerances.DROP_GAP, "m", failures,
                        {"steps": len(drop.time) - 1})]  # fmt: skip
    for kind, unit in ((REVOLUTE, "rad"), ("prismatic", "m")):
        tol = _tolerance(kind, tolerances.STOP_ANGLE, tolerances.STOP_LENGTH)
        worst, failures, details = 0.0, [], {}
        for c in _actuated(ctx):
            if c.kind != kind:
                continue
            values = drop.q[:, c.q - 1]
            beyond = float(max(c.lower - values.min(), values.max() - c.upper, 0.0))
            details[c.name] = {"min": float(values.min()), "max": float(values.max())}
            worst = max(worst, beyond)
            if beyond > tol:
                failures.append(Failure(source.file, f"joint {c.name}",
                                        f"{source.file} [mujoco]: {c.name} passes its range "
                                        f"{c.lower:.6g} .. {c.upper:.6g} by {beyond:.3e} {unit} "
                                        f"in the drop (stop tolerance {tol:g})"))  # fmt: skip
        what = "elbow, forearm" if kind == REVOLUTE else "rails"
        rows.append(CheckResult(f"drop: {MJCF} stops hold ({what})", GROUP, worst, tol, unit,
                                tuple(failures), details))  # fmt: skip
    warned = [Failure(source.file, "simulation", f"{source.file} [mujoco]: {drop.warnings} "
                      "warnings during the drop")] if drop.warnings else []  # fmt: skip
    rows.append(count_check(f"drop: {MJCF} no warnings", GROUP, "warnings", warned))
    return rows


def _window(ctx: Context, times, q_a, q_b, stops) -> tuple[int, str]:
    """How many samples to compare: all, or up to the first stop contact when the .osim has
    no stop force on some actuated coordinate."""
    missing = [c.name for c in _actuated(ctx) if c.name not in stops]
    if not missing:
        return len(times), f"{ctx.drop_duration:g} s"
    end = len(times)
    for c in _actuated(ctx):
        for q in (q_a, q_b):
            out = np.nonzero((q[:, c.q - 1] < c.lower) | (q[:, c.q - 1] > c.upper))[0]
            if out.size:
                end = min(end, int(out[0]))
    end = max(end, 1)
    return end, f"{times[end - 1]:.2f} s frictionless, to the first stop: the .osim has none"


def comparison_rows(ctx: Context, drop) -> list[CheckResult]:
    """MuJoCo's drop against OpenSim's, the actuated coordinates at OpenSim's sample times."""
    mj, os_ = ctx.sources[MJCF], ctx.sources[OPENSIM]
    times, q_os, stops, _wall, integrator = ctx.timed(
        "opensim drop", lambda: cached_opensim_drop(ctx.path("osim"), _actuated(ctx),
                                                    ctx.drop_duration))  # fmt: skip
    if any(c.name not in stops for c in _actuated(ctx)):
        drop = cached_mujoco_drop(ctx.engines[MJCF], ctx.drop_duration, friction=False)
    q_mj = np.stack([np.interp(times, drop.time, drop.q[:, k]) for k in range(18)], axis=1)
    end, window = _window(ctx, times, q_mj, q_os, stops)
    rows = []
    for kind, unit in ((REVOLUTE, "rad"), ("prismatic", "m")):
        tol = _tolerance(kind, tolerances.DROP_ANGLE, tolerances.DROP_LENGTH)
        worst, failures, details = 0.0, [], {}
        for c in _actuated(ctx):
            if c.kind != kind:
                continue
            diff = np.abs(q_mj[:end, c.q - 1] - q_os[:end, c.q - 1])
            diff = np.where(np.isnan(diff), np.inf, diff)
            k = int(np.argmax(diff))
            details[c.name] = {"worst": float(diff[k]), "time": float(times[k]),
                               "mujoco_end": float(q_mj[end - 1, c.q - 1]),
                               "opensim_end": float(q_os[end - 1, c.q - 1]),
                               "opensim_integrator": integrator}  # fmt: skip
            worst = max(worst, float(diff[k]))
            if diff[k] > tol:
                failures.append(Failure(
                    f"{mj.file}, {os_.file}", f"coordinate {c.name}",
                    f"passive drop: {c.name} differs by {diff[k]:.3e} {unit} > {tol:g} between "
                    f"MuJoCo ({mj.file}) and OpenSim ({os_.file}) at t = {times[k]:.2f} s",
                ))  # fmt: skip
        what = "elbow, forearm" if kind == REVOLUTE else "rails"
        rows.append(CheckResult(f"drop: {MJCF} ~ {OPENSIM} ({what}, {window})", GROUP, worst,
                                tol, unit, tuple(failures), details))  # fmt: skip
    return rows


def run(ctx: Context) -> list[CheckResult]:
    if MJCF not in ctx.engines or ctx.expected is None:
        return []
    engine = ctx.engines[MJCF]
    drop = ctx.timed("mujoco drop", lambda: cached_mujoco_drop(engine, ctx.drop_duration))
    rows = mujoco_rows(ctx, drop)
    if OPENSIM in ctx.engines:
        rows += comparison_rows(ctx, drop)
    return rows


__all__ = ["cached_mujoco_drop", "cached_opensim_drop", "opensim_drop", "run"]
