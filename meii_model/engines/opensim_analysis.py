"""From a states file to OpenSim analyses, fast (docs/opensim.md, "From a recording").

- :func:`states_trajectory`: ``StatesTrajectory.createFromStatesTable`` on the full model,
  without assembly (the states are closed and consistent already).
- :func:`report`: a TableReporter of body outputs (positions, velocities) over a trajectory.
- :func:`analyze`: AnalyzeTool with BodyKinematics through the API, on the analysis model
  (:func:`analysis_model_element`: the build's model without its loop closures), or
  :func:`run_setup` on the setup XML that ``meii-model motion --states`` writes.
- :func:`inverse_dynamics_tool_rows`: what OpenSim's InverseDynamicsTool reports for a
  motion of the closed chain (it ignores the PointConstraints), beside the closed-chain
  actuator forces of ``meii-model dynamics`` (a table of docs/dynamics.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from lxml import etree

from meii_model.engines._common import SAFE_PARSER
from meii_model.engines.opensim_engine import captured_log, opensim_module


def states_trajectory(model, states_path: str | Path):
    """The states of ``states_path`` for ``model`` (an initialised opensim.Model), without
    assembly. Each row is set with ``Model.setStateVariableValues`` (as AnalyzeTool does):
    ``createFromStatesTable`` sets coordinates through ``Coordinate.setValue``, which refuses
    the locked ones ("Unable to change its value") and leaves them NaN."""
    osim = opensim_module()
    table = osim.TimeSeriesTable(str(states_path))
    labels = list(table.getColumnLabels())
    names = model.getStateVariableNames()
    order = [names.get(i) for i in range(names.getSize())]
    missing = sorted(set(order) - set(labels))
    if missing:
        raise ValueError(f"{states_path}: states missing: {', '.join(missing)}")
    columns = [labels.index(name) for name in order]
    data = table.getMatrix().to_numpy()[:, columns]
    times = table.getIndependentColumn()
    trajectory = osim.StatesTrajectory()
    default = model.getWorkingState()
    for t, row in zip(times, data, strict=True):
        state = osim.State(default)
        state.setTime(t)
        model.setStateVariableValues(state, osim.Vector.createFromMat(row))
        trajectory.append(state)
    return trajectory


def report(osim_path: str | Path, states_path: str | Path,
           outputs: Sequence[str] = ("position", "linear_velocity")):  # fmt: skip
    """A TableReporter of every body's ``outputs`` over the states of ``states_path``:
    (column labels, values (N, k, 3) in ground, SI units, OpenSim's log)."""
    osim = opensim_module()
    with captured_log() as sink:
        model = osim.Model(str(osim_path))
        reporter = osim.TableReporterVec3()
        reporter.setName("body_reporter")
        bodies = model.getBodySet()
        for i in range(bodies.getSize()):
            for output in outputs:
                reporter.addToReport(bodies.get(i).getOutput(output))
        model.addComponent(reporter)
        model.initSystem()
        for state in states_trajectory(model, states_path):
            model.realizeReport(state)
        table = reporter.getTable()
        labels = list(table.getColumnLabels())
        values = np.array([
            [table.getRowAtIndex(i)[k].to_numpy() for k in range(len(labels))]
            for i in range(table.getNumRows())
        ])  # fmt: skip
        log = sink.getString()
    return labels, values, log


def analysis_model(osim_path: str | Path):
    """The build's model without loop closures or meshes, as an opensim.Model."""
    import tempfile

    from meii_model.writers._format import xml_bytes

    osim = opensim_module()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "analysis.osim"
        path.write_bytes(xml_bytes(analysis_model_element(Path(osim_path))))
        return osim.Model(str(path))


def analyze(
    osim_path: str | Path, states_path: str | Path, results: str | Path
) -> tuple[Path, str]:
    """BodyKinematics through the AnalyzeTool API; (the positions file, OpenSim's log)."""
    osim = opensim_module()
    results = Path(results)
    with captured_log() as sink:
        model = analysis_model(osim_path)
        model.initSystem()
        kinematics = osim.BodyKinematics()
        kinematics.setInDegrees(False)
        model.addAnalysis(kinematics)  # the model owns its analyses; the tool runs them
        tool = osim.AnalyzeTool(model)
        tool.setName("analysis")
        tool.setOutputPrecision(16)  # as the setup XML: the files hold every digit
        tool.setStatesFileName(str(states_path))
        tool.setLoadModelAndInput(True)
        table = osim.TimeSeriesTable(str(states_path))
        times = table.getIndependentColumn()
        tool.setInitialTime(times[0])
        tool.setFinalTime(times[-1])
        tool.setResultsDir(str(results))
        tool.run()
        log = sink.getString()
    return results / "analysis_BodyKinematics_pos_global.sto", log


def run_setup(setup_path: str | Path) -> tuple[Path, str]:
    """Run an AnalyzeTool setup XML; (the BodyKinematics positions file, OpenSim's log)."""
    osim = opensim_module()
    setup_path = Path(setup_path)
    with captured_log() as sink:
        tool = osim.AnalyzeTool(str(setup_path))
        tool.run()
        log = sink.getString()
    results = setup_path.parent / tool.getResultsDir()
    return results / f"{tool.getName()}_BodyKinematics_pos_global.sto", log


def read_table(path: str | Path) -> tuple[list[str], np.ndarray]:
    """(column labels, values (N, k)) of an OpenSim results file."""
    osim = opensim_module()
    table = osim.TimeSeriesTable(str(path))
    return list(table.getColumnLabels()), table.getMatrix().to_numpy().copy()


def analysis_model_element(osim_path: Path) -> etree._Element:
    """The build's ``.osim`` without its PointConstraints, the wrist body's WeldConstraint
    (the states close them already) and attached meshes (read as a regular file within the
    size limit of a model file, never through a link)."""
    from meii_model.errors import InputError
    from meii_model.files.reading import read_regular

    data = read_regular(osim_path, str(osim_path), "model file", follow=False)
    try:
        root = etree.fromstring(data, SAFE_PARSER)
    except etree.XMLSyntaxError as exc:
        raise InputError(f"{osim_path}: not well-formed XML ({exc})") from None
    for tag in ("PointConstraint", "WeldConstraint", "attached_geometry"):
        for element in list(root.iter(tag)):
            element.getparent().remove(element)
    model = root.find("Model")
    model.set("name", f"{model.get('name')}_analysis")
    return root


def inverse_dynamics_tool_rows(build_dir, motion_file, ours_file) -> list[tuple[str, float, float]]:
    """(coordinate, InverseDynamicsTool's generalized force at t = 0, ours) for every
    coordinate of the model: ours is the actuator force on the five actuated ones and 0
    on the others (passive ones are locked; dependent ones carry no actuator)."""
    import tempfile
    from pathlib import Path

    from meii_model.engines.opensim_engine import captured_log, opensim_module
    from meii_model.writers.osim import FILENAME

    osim = opensim_module()
    with tempfile.TemporaryDirectory() as tmp, captured_log():
        model = osim.Model(str(Path(build_dir) / FILENAME))
        model.initSystem()
        tool = osim.InverseDynamicsTool()
        tool.setModel(model)
        tool.setCoordinatesFileName(str(motion_file))
        table = osim.TimeSeriesTable(str(motion_file))
        times = np.array(table.getIndependentColumn())
        tool.setStartTime(float(times[0]))
        tool.setEndTime(float(times[-1]))
        tool.setLowpassCutoffFrequency(-1)
        tool.setResultsDir(tmp)
        tool.setOutputGenForceFileName("id.sto")
        tool.run()
        result = osim.TimeSeriesTable(str(Path(tmp) / "id.sto"))
        tool_row = {label: float(result.getDependentColumn(label).to_numpy()[0])
                    for label in result.getColumnLabels()}  # fmt: skip
    ours_table = osim.TimeSeriesTable(str(ours_file))
    ours_row = {label: float(ours_table.getDependentColumn(label).to_numpy()[0])
                for label in ours_table.getColumnLabels()}  # fmt: skip
    return [(label, value, ours_row.get(label, 0.0)) for label, value in tool_row.items()]


def inverse_dynamics_tool_table(rows) -> str:
    lines = ["| column | InverseDynamicsTool | meii-model dynamics |", "|---|---:|---:|"]
    for label, tool, ours in rows:
        lines.append(f"| {label} | {tool:+.3f} | {ours:+.3f} |")
    return "\n".join(lines)


__all__ = [
    "analysis_model", "analysis_model_element", "analyze", "inverse_dynamics_tool_rows",
    "inverse_dynamics_tool_table", "read_table", "report", "run_setup", "states_trajectory",
]  # fmt: skip
