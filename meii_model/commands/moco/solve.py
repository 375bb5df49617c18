"""Running one MocoInverse study: its settings, its log, its progress, its answer.

Moco's CasADi solver drives IPOPT, which prints its iteration log straight to the process's
standard output (file descriptor 1), as OpenSim's console log does. :func:`native_stdout`
reads that descriptor through a pipe while the solver runs: the user's standard output
stays clean, the iterations feed the progress line, and the log is kept for the reason of
a failure.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from meii_model.engines.opensim_engine import captured_log, opensim_module
from meii_model.engines.opensim_moco import moco_reason
from meii_model.errors import StudyFailed

#: IPOPT's iteration line: the iteration, the objective and the constraint violation.
_ITERATION = re.compile(r"^\s*(\d+)r?\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s")
#: IPOPT's iteration budget unless one is given.
MAX_ITERATIONS = 500
#: How much of the solver's log is kept for a failure's reason.
LOG_LINES = 200


@dataclass(frozen=True)
class SolverSettings:
    """The settings of a MocoInverse solve (MocoCasADiSolver, IPOPT).

    ``mesh_interval`` (s) sets the Hermite-Simpson mesh; ``convergence_tolerance`` and
    ``constraint_tolerance`` are IPOPT's; the Jacobians are by forward finite differences
    with CasADi's randomised sparsity detection (the dense default is ten times slower on
    this model); ``threads`` is Moco's ``parallel`` (0: one thread)."""

    mesh_interval: float
    convergence_tolerance: float = 1e-3
    constraint_tolerance: float = 1e-4
    max_iterations: int = MAX_ITERATIONS
    threads: int = 0
    multiplier_weight: float | None = None  # Moco's minimize_lagrange_multipliers

    def as_dict(self) -> dict:
        return {
            "problem": "MocoInverse (kinematics prescribed)",
            "solver": "MocoCasADiSolver", "optimizer": "IPOPT",
            "transcription": "hermite-simpson",
            "convergence_tolerance": self.convergence_tolerance,
            "constraint_tolerance": self.constraint_tolerance,
            "max_iterations": self.max_iterations,
            "finite_differences": "forward", "sparsity_detection": "random",
            "threads": self.threads,
            "lagrange_multiplier_weight": self.multiplier_weight,
        }  # fmt: skip


@dataclass(eq=False)
class SolveResult:
    """What one solve gave: Moco's solution (unsealed when it failed), and its figures."""

    solution: Any  # opensim.MocoSolution
    study: Any  # opensim.MocoStudy
    success: bool
    status: str
    iterations: int
    objective: float
    wall_time: float
    intervals: int
    log: list[str] = field(default_factory=list)

    def controls(self, path: str) -> np.ndarray:
        return self.solution.getControlMat(path).ravel().copy()

    @property
    def time(self) -> np.ndarray:
        return self.solution.getTimeMat().ravel().copy()

    def reason(self) -> str:
        """Moco's reason for a failure: its status and IPOPT's EXIT line."""
        exits = [line for line in self.log if line.startswith("EXIT:")]
        return f"{self.status}" + (f" ({exits[-1]})" if exits else "")


@contextlib.contextmanager
def native_stdout(on_line: Callable[[str], None] | None = None) -> Iterator[list[str]]:
    """Read what native code writes to file descriptor 1 while the block runs: each line is
    passed to ``on_line`` and the last :data:`LOG_LINES` are kept."""
    kept: list[str] = []
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no descriptor 1 to redirect
        yield kept
        return
    read_end, write_end = os.pipe()

    def reader() -> None:
        with os.fdopen(read_end, "r", encoding="utf-8", errors="replace") as pipe:
            for line in pipe:
                text = line.rstrip()
                kept.append(text)
                del kept[:-LOG_LINES]
                if on_line is not None:
                    with contextlib.suppress(Exception):
                        on_line(text)

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    os.dup2(write_end, 1)
    os.close(write_end)
    try:
        yield kept
    finally:
        with contextlib.suppress(Exception):
            opensim_module().Logger.flush()
        os.dup2(saved, 1)  # closes the pipe's last write end: the reader sees its end
        os.close(saved)
        thread.join(timeout=10)


def iteration_reporter(label: str, progress: Callable[[str], None] | None):
    """An ``on_line`` for :func:`native_stdout` that reports IPOPT's iterations."""
    if progress is None:
        return None

    def on_line(line: str) -> None:
        found = _ITERATION.match(line)
        if found:
            progress(f"{label}: iteration {found.group(1)}, constraint violation "
                     f"{float(found.group(3)):.1e}")  # fmt: skip

    return on_line


def configure_solver(study, settings: SolverSettings):
    """The study's CasADi solver with :class:`SolverSettings`."""
    osim = opensim_module()
    solver = osim.MocoCasADiSolver.safeDownCast(study.updSolver())
    solver.set_optim_convergence_tolerance(settings.convergence_tolerance)
    solver.set_optim_constraint_tolerance(settings.constraint_tolerance)
    solver.set_optim_max_iterations(settings.max_iterations)
    solver.set_optim_sparsity_detection("random")
    solver.set_optim_finite_difference_scheme("forward")
    solver.set_parallel(settings.threads)
    if settings.multiplier_weight is not None:
        solver.set_minimize_lagrange_multipliers(True)
        solver.set_lagrange_multiplier_weight(settings.multiplier_weight)
    return solver


def prescribed_states(study, solution):
    """The coordinate values and speeds MocoInverse prescribed (its ``position_motion``
    splines) at the solution's times: what ``MocoInverse.solve`` adds to its solution."""
    osim = opensim_module()
    rep = study.getProblem().createRep()  # kept alive: the model below belongs to it
    motion = osim.PositionMotion.safeDownCast(
        rep.getModelBase().getComponent("/position_motion"))  # fmt: skip
    times = osim.StdVectorDouble([float(t) for t in solution.getTimeMat().ravel()])
    table = motion.exportToTable(times)
    del rep
    return table


def _inverse_study(model, table, span: tuple[float, float], settings: SolverSettings,
                   assemble: bool, label: str):
    """The initialised study: MocoInverse's own (``assemble``), or the same problem set up
    here without its assembly of every frame (module docstring of
    :mod:`meii_model.commands.moco.assistance`)."""
    osim = opensim_module()
    if assemble:
        inverse = osim.MocoInverse()
        inverse.setName(label)
        inverse.setModel(osim.ModelProcessor(model))
        inverse.setKinematics(osim.TableProcessor(table))
        inverse.set_initial_time(float(span[0]))
        inverse.set_final_time(float(span[1]))
        inverse.set_mesh_interval(settings.mesh_interval)
        inverse.set_kinematics_allow_extra_columns(True)
        return inverse.initialize()
    prescribed = osim.Model(model)
    prescribed.initSystem()
    motion = osim.PositionMotion.createFromTable(prescribed, table, True)
    motion.setName("position_motion")
    prescribed.addComponent(motion)
    prescribed.initSystem()
    study = osim.MocoStudy()
    study.setName(label)
    problem = study.updProblem()
    problem.setModelAsCopy(prescribed)
    problem.setTimeBounds(float(span[0]), float(span[1]))
    problem.addGoal(osim.MocoControlGoal("excitation_effort"))
    problem.addGoal(osim.MocoInitialActivationGoal("initial_activation"))
    solver = study.initCasADiSolver()
    solver.set_multibody_dynamics_mode("implicit")
    solver.set_interpolate_control_mesh_interior_points(False)
    solver.set_minimize_implicit_auxiliary_derivatives(True)
    solver.set_implicit_auxiliary_derivatives_weight(0.01)
    solver.set_num_mesh_intervals(intervals(span, settings.mesh_interval))
    return study


def intervals(span: tuple[float, float], interval: float) -> int:
    """MocoInverse's number of mesh intervals for ``span`` at ``interval``."""
    return int(np.ceil((span[1] - span[0]) / interval - 1e-9))


def solve_inverse(model, table, span: tuple[float, float], settings: SolverSettings,
                  configure: Callable[[Any], None] | None = None, label: str = "moco",
                  progress: Callable[[str], None] | None = None,
                  assemble: bool = True) -> SolveResult:  # fmt: skip
    """The actuator controls of ``model`` (an ``opensim.Model``) along the kinematics
    ``table`` (an ``opensim.TimeSeriesTable`` of coordinate values) over ``span`` (s), the
    kinematics prescribed: MocoInverse (which first assembles every frame to the model's
    constraints), or with ``assemble`` False the same problem on the frames as given.
    ``configure(study)`` may change the initialised study (goals, bounds) before it is
    solved. A failure is a :class:`SolveResult` with ``success`` False; an OpenSim
    exception is StudyFailed with OpenSim's reason."""
    start = time.perf_counter()
    with captured_log(), native_stdout(iteration_reporter(label, progress)) as log:
        try:
            study = _inverse_study(model, table, span, settings, assemble, label)
            configure_solver(study, settings)
            if configure is not None:
                configure(study)
            if progress is not None:
                progress(f"{label}: solving")
            solution = study.solve()
        except RuntimeError as exc:
            raise StudyFailed(f"Moco cannot solve {label}: {moco_reason(exc)}") from None
        success = bool(solution.success())
        if not success:
            solution.unseal()
        solution.insertStatesTrajectory(prescribed_states(study, solution))
    wall = time.perf_counter() - start
    return SolveResult(solution, study, success, str(solution.getStatus()),
                       int(solution.getNumIterations()), float(solution.getObjective()), wall,
                       intervals(span, settings.mesh_interval), list(log))  # fmt: skip


__all__ = ["MAX_ITERATIONS", "SolveResult", "SolverSettings", "configure_solver", "intervals",
           "iteration_reporter", "native_stdout", "prescribed_states",
           "solve_inverse"]  # fmt: skip
