"""The same inertia gives the same dynamics in every engine: M(q) and g(q) agree.

The mass check compares numbers; this one compares what the engines make of them, so it
sees mass properties that are numerically right but placed or oriented wrongly in a file
(an ``<inertial><origin rpy>`` rotated, a COM in the wrong frame) as the engines read them.

At the first ``DYNAMICS_SAMPLES`` configurations (all 18 coordinates set, loops closed),
for every source:

- ``reference``: the model rebuilt from the manifest (:func:`model_dynamics`: every body's
  Jacobian from the model's joints, M = sum m Jv^T Jv + Jw^T I Jw, g = -sum m Jv^T gravity);
- ``urdf/pinocchio``: ``crba`` and ``computeGeneralizedGravity``;
- ``urdf/mujoco``: ``mj_fullM`` and ``qfrc_bias`` after ``mj_forward`` at qvel = 0;
- ``mjcf/mujoco``: the same from the MJCF, with the file's own gravity;
- ``osim/opensim``: ``calcM`` and the residual of the gravity body forces, u order mapped
  to q1..q18 by probing unit speeds, with the file's own gravity;

the joint-space mass matrix M(q) (18 x 18, q1..q18) of the open tree (constraints ignored)
and the gravity generalized force g(q), gravity (0, -9.80665, 0) m/s^2 in frame 0 (y up;
set explicitly in Pinocchio and MuJoCo, a URDF carries none). Every pair of sources: the
worst |dM| / max|M| and |dg| / max|g| per configuration (two rows per pair). Every M must be
symmetric and positive definite. A left build's files must have the right arm's M and g:
the mirror preserves kinetic and potential energy (gravity lies in the mirror plane).

A failure names the files, the pair, the worst entry (coordinate names), the coordinates
whose rows differ, and the worst configuration.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from meii_model.dynamics.open_tree import tree_dynamics
from meii_model.kinematics.serial import COORDINATE_INDEX, COORDINATES, REVOLUTE, as_q
from meii_model.params import GRAVITY
from meii_model.robot.model import Inertial, RobotModel, mirror_model
from meii_model.validate import tolerances
from meii_model.validate.context import Context, PoseSource, first_line
from meii_model.validate.report import CheckResult, Failure, count_check
from meii_model.writers._format import Z_UP_ROTATION

GROUP = "dynamics"
REFERENCE = "reference"
REFERENCE_SOURCE = PoseSource(REFERENCE, "", "numpy")
REFERENCE_LABEL = "reference dynamics (model rebuilt from manifest.json)"
MIRROR_LABEL = "the right arm's reference dynamics"
ENGINES = ("urdf/pinocchio", "urdf/mujoco", "osim/opensim", "mjcf/mujoco")
MUJOCO = "urdf/mujoco"
MJCF = "mjcf/mujoco"
#: Which stand-in inertials a source's file carries (``model.Inertial.stand_in``): the URDF's
#: on every massless link, the MJCF's on the moving ones; the model and the .osim none.
STAND_IN_FAMILY = {"urdf/pinocchio": "urdf", "urdf/mujoco": "urdf", MJCF: "mjcf"}
OPENSIM = "osim/opensim"
NAMES = tuple(c.name for c in COORDINATES)


def mass_bodies(model: RobotModel, stand_ins: str | None = None):
    """(body the mass rides on, inertial) of every mass of the model; with ``stand_ins``
    "urdf" or "mjcf" also the stand-in inertials that file carries (its massless links but
    the root, and in the URDF the closure frame links at their points)."""
    out = [(b.name, b.inertial) for b in model.bodies if b.inertial is not None]
    if stand_ins is None:
        return out
    stand_in = Inertial.stand_in()
    out += [(name, stand_in) for name in model.massless_links()]
    if stand_ins == "urdf":
        for c in model.closures:
            for body, point in ((c.body_1, c.point_1), (c.body_2, c.point_2)):
                out.append((body, Inertial(stand_in.mass, np.asarray(point, float),
                                           stand_in.inertia)))  # fmt: skip
    return out


def model_dynamics(model: RobotModel, q, gravity=GRAVITY,
                   stand_ins: str | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """M (N, 18, 18) and g (N, 18) of the model's tree at coordinates q (N, 18), from its
    joints and inertials alone (no file, no engine); ``stand_ins``: with the stand-in
    inertials of that format's file (:func:`mass_bodies`). The tree's dynamics are
    ``dynamics.open_tree.tree_dynamics``.
    """
    q = as_q(q)
    return tree_dynamics(model.joints, mass_bodies(model, stand_ins), model.link_poses(q),
                         COORDINATE_INDEX, gravity)


def chosen(q: np.ndarray) -> list[int]:
    """The configurations the check computes: the first ``DYNAMICS_SAMPLES``."""
    return list(range(min(len(q), tolerances.DYNAMICS_SAMPLES)))


def tolerance(*keys: str) -> float:
    """Sources whose files carry different stand-in masses differ by them
    (docs/validation.md); the others by round-off only. The reference is computed with
    the stand-ins of the source it is compared with."""
    families = {STAND_IN_FAMILY.get(key) for key in keys if key != REFERENCE}
    return tolerances.DYNAMICS_MUJOCO if len(families) > 1 else tolerances.DYNAMICS


# --------------------------------------------------------------------------------------
# Computing.


def _compute(ctx: Context, key: str, q: np.ndarray):
    if key == REFERENCE:
        return model_dynamics(ctx.expected, q)
    engine = ctx.engines[key]
    if key in (OPENSIM, MJCF):
        return engine.dynamics(q)  # the file's gravity: part of what is checked
    gravity = np.asarray(GRAVITY, dtype=float)
    if ctx.up == "z":  # the URDF's world is +z up: frame 0's -y is its -z
        gravity = Z_UP_ROTATION @ gravity
    return engine.dynamics(q, gravity)


def _sources(ctx: Context) -> list[PoseSource]:
    out = [REFERENCE_SOURCE] if ctx.expected is not None else []
    return out + [ctx.sources[k] for k in ENGINES if k in ctx.engines and k in ctx.sources]


def _label(source: PoseSource) -> str:
    return REFERENCE_LABEL if source.key == REFERENCE else source.label


def _files(*sources: PoseSource) -> str:
    return ", ".join(s.file for s in sources if s.file)


# --------------------------------------------------------------------------------------
# Comparing.


def relative_errors(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| / max(max|a|, max|b|) per configuration (axis 0), entry by entry; NaN and a
    difference at zero scale give infinity."""
    axes = tuple(range(1, a.ndim))
    scale = np.maximum(np.max(np.abs(a), axis=axes), np.max(np.abs(b), axis=axes))
    diff = np.abs(a - b)
    shape = (-1,) + (1,) * (a.ndim - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(diff == 0, 0.0, diff / scale.reshape(shape))
    return np.where(np.isnan(rel), np.inf, rel)


def _unit(*indices: int) -> str:
    """SI unit of M[i, j] (kg, kg m, kg m^2) or g[i] (N, N m)."""
    revolute = sum(COORDINATES[i].kind == REVOLUTE for i in indices)
    if len(indices) == 1:
        return "N m" if revolute else "N"
    return ("kg", "kg m", "kg m^2")[revolute]


def q_ranges(indices) -> str:
    """Coordinate indices (0-based) as "q1-q6, q8"."""
    numbers = sorted(int(i) + 1 for i in indices)
    parts, start = [], None
    for k, number in enumerate(numbers):
        if start is None:
            start = number
        if k + 1 == len(numbers) or numbers[k + 1] != number + 1:
            parts.append(f"q{start}" if start == number else f"q{start}-q{number}")
            start = None
    return ", ".join(parts)


def _gravity_note(ctx: Context, *sources: PoseSource) -> str:
    if not any(s.key == OPENSIM for s in sources):
        return ""
    found = ctx.engines[OPENSIM].gravity
    if np.array_equal(found, np.asarray(GRAVITY)):
        return ""
    return f" (the .osim's gravity is {found.tolist()} m/s^2; expected {list(GRAVITY)})"


def _compare(ctx, subset, a: PoseSource, b: PoseSource, quantity: str, va, vb, tol: float,
             name: str | None = None, label_b: str | None = None) -> CheckResult:  # fmt: skip
    """One row: M (N, 18, 18) or g (N, 18) of two sources."""
    rel = relative_errors(va, vb)
    per_config = rel.reshape(len(subset), -1).max(axis=1)
    k = int(np.argmax(per_config))
    worst = float(per_config[k])
    entry = tuple(sorted(np.unravel_index(int(np.argmax(rel[k])), rel[k].shape)))  # i <= j
    symbol = "M" if quantity == "M" else "g"
    names = ", ".join(NAMES[i] for i in entry)
    qs = ", ".join(f"q{i + 1}" for i in entry)
    details = {
        "sources": [_label(a), label_b or _label(b)], "configurations": subset,
        "per_configuration": per_config, "configuration": subset[k],
        "worst_entry": [NAMES[i] for i in entry],
        "worst_absolute": float(np.abs(va[k] - vb[k])[entry]),
    }  # fmt: skip
    failures = []
    if worst > tol:
        c = subset[k]
        bad = rel[k] > tol
        rows = np.flatnonzero(bad.any(axis=-1)) if bad.ndim == 2 else np.flatnonzero(bad)
        count = int(np.sum(per_config > tol))
        difference = float(np.abs(va[k] - vb[k])[entry])
        scale = f"max|{symbol}|"
        failures.append(Failure(
            file=_files(a, b), element=f"{symbol}[{names}]",
            message=f"{_label(a)} vs {label_b or _label(b)}: {symbol}[{names}] ({qs}) differs "
            f"by {difference:.3e} {_unit(*entry)} = {worst:.3e} of {scale} > {tol:g} in "
            f"{count} of {len(subset)} configurations (rows that differ: {q_ranges(rows)})"
            f"{_gravity_note(ctx, a, b)}; the worst",
            configuration=c, q=tuple(map(float, ctx.q[c])),
        ))  # fmt: skip
    return CheckResult(
        name or f"dynamics {symbol}(q): {a.key} ~ {b.key}", GROUP, worst, tol, "relative",
        tuple(failures), details,
    )  # fmt: skip


def physical_problems(mass: np.ndarray) -> list[str]:
    """Why one M (18, 18) is not a mass matrix: asymmetric or not positive definite beyond
    round-off (empty when it is)."""
    if not np.all(np.isfinite(mass)):
        return ["not finite"]
    problems = []
    scale = np.max(np.abs(mass))
    asymmetry = float(np.max(np.abs(mass - mass.T)) / scale) if scale > 0 else 0.0
    if asymmetry > tolerances.DYNAMICS_SYMMETRY:
        problems.append(f"not symmetric: max|M - M^T| / max|M| = {asymmetry:.3e} > "
                        f"{tolerances.DYNAMICS_SYMMETRY:g}")  # fmt: skip
    eigen = np.linalg.eigvalsh((mass + mass.T) / 2)
    if not eigen[0] > tolerances.DYNAMICS_DEFINITE * eigen[-1]:
        problems.append(f"not positive definite: eigenvalues {eigen[0]:.3e} .. {eigen[-1]:.3e}")
    return problems


def _validity(ctx: Context, subset, computed: dict) -> CheckResult:
    failures, details = [], {}
    for key, (source, mass, _) in computed.items():
        eigen = np.linalg.eigvalsh((mass + np.swapaxes(mass, -1, -2)) / 2)
        details[key] = {"min_eigenvalue": float(eigen[:, 0].min()),
                        "max_eigenvalue": float(eigen[:, -1].max())}  # fmt: skip
        for i, c in enumerate(subset):
            problems = physical_problems(mass[i])
            if problems:
                failures.append(Failure(
                    _files(source) or "(model)", "M",
                    f"{_label(source)}: M(q) is {'; '.join(problems)}",
                    configuration=c, q=tuple(map(float, ctx.q[c])),
                ))  # fmt: skip
                break  # the first configuration says it
    return count_check("dynamics: M(q) symmetric positive definite (every source)", GROUP,
                       "invalid", failures, details)  # fmt: skip


def _mirror(ctx: Context, subset, q, computed: dict) -> list[CheckResult]:
    """Left build: every file's M and g are the right arm's (computed from the right model,
    the mirror image of the expected one)."""
    if ctx.arm != "left" or ctx.expected is None:
        return []
    right = mirror_model(ctx.expected)
    results = []
    for key, (source, m, g) in computed.items():
        if key == REFERENCE:
            continue
        mass, force = model_dynamics(right, q, stand_ins=STAND_IN_FAMILY.get(key))
        tol = tolerance(key, REFERENCE)
        for quantity, va, vb in (("M", m, mass), ("g", g, force)):
            results.append(_compare(
                ctx, subset, source, REFERENCE_SOURCE, quantity, va, vb, tol,
                name=f"dynamics mirror {quantity}(q): {key} = right arm", label_b=MIRROR_LABEL,
            ))  # fmt: skip
    return results


def run(ctx: Context) -> list[CheckResult]:
    subset = chosen(ctx.q)
    q = ctx.q[subset]
    computed, results = {}, []
    for source in _sources(ctx):
        key = source.key
        try:
            mass, force = ctx.timed(f"dynamics {key}", lambda k=key: _compute(ctx, k, q))
        except Exception as exc:  # noqa: BLE001 - an engine that cannot compute fails its file
            failure = Failure(_files(source) or "(model)", "dynamics",
                              f"{_label(source)}: cannot compute M(q) and g(q): "
                              f"{first_line(exc)}")  # fmt: skip
            results.append(CheckResult(f"dynamics: {key} could not compute", GROUP, np.inf,
                                       tolerance(key), "relative", (failure,)))  # fmt: skip
            continue
        computed[source.key] = (source, mass, force)
    references = {}
    for ka, kb in combinations(computed, 2):
        (a, ma, ga), (b, mb, gb) = computed[ka], computed[kb]
        family = STAND_IN_FAMILY.get(kb)
        if ka == REFERENCE and family is not None:  # the model with that file's stand-ins
            if family not in references:
                references[family] = model_dynamics(ctx.expected, q, stand_ins=family)
            ma, ga = references[family]
        tol = tolerance(ka, kb)
        results.append(_compare(ctx, subset, a, b, "M", ma, mb, tol))
        results.append(_compare(ctx, subset, a, b, "g", ga, gb, tol))
    if computed:
        results.append(_validity(ctx, subset, computed))
    results += _mirror(ctx, subset, q, computed)
    return results


__all__ = ["chosen", "model_dynamics", "physical_problems", "q_ranges", "relative_errors", "run"]
