"""The kinematics a MocoInverse prescribes, as an OpenSim table, and Moco's answers as arrays.

MocoInverse prescribes every coordinate from a table of their values (``<path>/value``,
SI units, ``inDegrees=no``): the speeds and accelerations are the derivatives of splines
through them. Every other state variable of the model (the dissipated energy of a
BushingForce, such as a coupled model's cuffs) must have a column too, or Moco starts it at
NaN: it gets zeros.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from meii_model.engines.opensim_engine import opensim_module
from meii_model.errors import InputError


def coordinate_paths(model) -> dict[str, str]:
    """Coordinate name -> its absolute path in an initialised ``opensim.Model``."""
    coordinates = model.getCoordinateSet()
    return {coordinates.get(i).getName(): coordinates.get(i).getAbsolutePathString()
            for i in range(coordinates.getSize())}  # fmt: skip


def kinematics_table(model, time: np.ndarray, values: Mapping[str, np.ndarray]):
    """An ``opensim.TimeSeriesTable`` of every coordinate of ``model`` (initialised) at
    ``time`` (N,) from ``values`` (name -> (N,) in rad or m), and a zero column for every
    state variable that is not a coordinate's. A coordinate without values is an
    InputError."""
    osim = opensim_module()
    paths = coordinate_paths(model)
    missing = sorted(set(paths) - set(values))
    if missing:
        raise InputError(f"no motion for the coordinates {', '.join(missing)}")
    labels = [f"{paths[name]}/value" for name in paths]
    columns = [np.asarray(values[name], dtype=float) for name in paths]
    coordinate_states = {f"{p}/{kind}" for p in paths.values() for kind in ("value", "speed")}
    names = model.getStateVariableNames()
    for i in range(names.getSize()):
        name = names.get(i)
        if name not in coordinate_states:
            labels.append(name)
            columns.append(np.zeros(len(time)))
    table = osim.TimeSeriesTable()
    table.setColumnLabels(labels)
    table.addTableMetaDataString("inDegrees", "no")
    data = np.column_stack(columns)
    for k, t in enumerate(np.asarray(time, dtype=float)):
        table.appendRow(float(t), osim.RowVector(data[k].tolist()))
    return table


def interpolate(time: np.ndarray, source_time: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Columns of ``values`` (N, k) at ``source_time`` (N,) linearly at ``time`` (M,)."""
    values = np.asarray(values, dtype=float)
    return np.column_stack([np.interp(time, source_time, values[:, k])
                            for k in range(values.shape[1])])  # fmt: skip





#: Position-level equations of each constraint class, and their units: (count, kinds).
EQUATIONS = {"PointConstraint": ("m",) * 3, "WeldConstraint": ("rad",) * 3 + ("m",) * 3}


def worst_constraint_errors(model, solution) -> dict:
    """The largest errors of the model's constraints over the states of a Moco
    ``solution``: in all (``position``: the largest ``getQErr`` entry, m or rad;
    ``velocity``: of ``getUErr``) and per constraint (``by_constraint``: its largest
    position error per unit, when every constraint's class is one of :data:`EQUATIONS`)."""
    state = model.initSystem()
    paths = coordinate_paths(model)
    coordinates = model.getCoordinateSet()
    values = {name: solution.getStateMat(f"{p}/value").ravel() for name, p in paths.items()}
    speeds = {name: solution.getStateMat(f"{p}/speed").ravel() for name, p in paths.items()}
    constraints = model.getConstraintSet()
    items = [constraints.get(i) for i in range(constraints.getSize())]
    kinds = [(c.getName(), EQUATIONS.get(c.getConcreteClassName())) for c in items]
    position = np.zeros(state.getNQErr())
    velocity = 0.0
    for k in range(solution.getNumTimes()):
        for name in paths:
            coordinate = coordinates.get(name)
            coordinate.setValue(state, float(values[name][k]), False)
            coordinate.setSpeedValue(state, float(speeds[name][k]))
        model.realizeVelocity(state)
        position = np.maximum(position, np.abs(state.getQErr().to_numpy()))
        velocity = max(velocity, float(np.max(np.abs(state.getUErr().to_numpy()), initial=0.0)))
    out = {"position": float(position.max(initial=0.0)), "velocity": velocity}
    if all(units is not None for _, units in kinds) and \
            sum(len(units) for _, units in kinds) == position.size:  # fmt: skip
        by, at = {}, 0
        for name, units in kinds:
            part = position[at:at + len(units)]
            at += len(units)
            by[name] = {unit: float(max(v for v, u in zip(part, units, strict=True) if u == unit))
                        for unit in sorted(set(units))}  # fmt: skip
        out["by_constraint"] = by
    return out


__all__ = ["coordinate_paths", "interpolate", "kinematics_table", "worst_constraint_errors"]
