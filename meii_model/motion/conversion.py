"""The whole conversion: a recording CSV to a .mot file for the model of a build folder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model import __version__, csv_input
from meii_model.errors import InputError
from meii_model.motion.model_info import ModelInfo, load_model_info
from meii_model.motion.mot_format import Progress, write_mot
from meii_model.motion.recording import read_recording
from meii_model.motion.solve import Motion, solve_motion
from meii_model.params import DEFAULT, Params

#: The option that names the output in messages (``meii-model motion -o``).
OUTPUT_OPTION = "-o"
STATES_OPTION = "--states"


@dataclass(frozen=True, eq=False)
class Conversion:
    """What :func:`convert` did: the file, the frames written and the rows left out."""

    path: Path
    motion: Motion
    frames: int

    @property
    def skipped(self) -> int:
        return self.motion.bad_count


def _check_states_paths(csv_path: Path, out_path: Path, states_path: Path, setup: bool) -> None:
    """The states file and the analysis files may replace neither an input nor each other."""
    from meii_model.motion.analysis_setup import check_analysis_paths

    csv_input.check_output(states_path, STATES_OPTION)
    if states_path.resolve() in {csv_path.resolve(), out_path.resolve()}:
        raise InputError(f"{STATES_OPTION} {states_path}: is the input or the -o file")
    if setup:
        check_analysis_paths(out_path, (csv_path, out_path, states_path))


def convert(
    csv_path: str | Path, model: str | Path | ModelInfo, out_path: str | Path,
    source: str | None = None, skip_bad: bool = False, params: Params = DEFAULT,
    progress: Progress | None = None, states_path: str | Path | None = None,
) -> Conversion:  # fmt: skip
    """Convert a recording CSV into an OpenSim .mot file for the model of a build folder.

    A bad row raises InputError naming its row, line and reason, unless ``skip_bad``: then
    it is left out (see :attr:`Conversion.motion` ``.bad_rows()``). An output that cannot be
    written is refused before any work is done where that can be known (a folder, a folder
    that does not exist), else when it is written; either is an InputError.
    """
    csv_input.check_output(out_path, OUTPUT_OPTION)
    if states_path is not None:
        _check_states_paths(Path(csv_path), Path(out_path), Path(states_path),
                            not isinstance(model, ModelInfo))  # fmt: skip
    info = model if isinstance(model, ModelInfo) else load_model_info(model)
    if states_path is not None and not isinstance(model, ModelInfo):
        from meii_model.motion.analysis_setup import build_osim

        try:  # the AnalyzeTool setup runs the build's .osim: refuse a build without it
            build_osim(Path(model))
        except InputError as exc:
            raise InputError(f"--states needs the build's .osim: {exc}") from None
    recording = read_recording(csv_path, source)
    motion = solve_motion(recording, info, params, progress)
    bad = motion.bad_count
    if bad and not skip_bad:
        first = motion.bad_rows(1)[0]
        more = f"; {bad} bad rows in all" if bad > 1 else ""
        raise InputError(f"{csv_path}: {first}{more} (--skip-bad leaves bad rows out)")
    ok = motion.ok
    frames = int(np.count_nonzero(ok))
    if frames == 0:
        raise InputError(f"{csv_path}: every row is bad; first: {motion.bad_rows(1)[0]}")
    metadata = {
        "model": info.robot_name or "unknown",
        "arm": info.arm or "unknown",
        "source": recording.source,
        "input": Path(csv_path).name,
        "skipped_rows": str(bad),
        "units": "SI: time in s, revolute coordinates in rad, prismatic coordinates in m",
        "generator": f"meii-model {__version__} motion",
    }
    time, q = (recording.time, motion.q) if not bad else (recording.time[ok], motion.q[ok])
    path = write_mot(out_path, time, q, info.names, metadata, progress, OUTPUT_OPTION)
    if states_path is not None:  # values and speeds, and an AnalyzeTool setup beside the .mot
        from meii_model.motion.analysis_setup import write_analysis_files
        from meii_model.motion.solve import GIVEN
        from meii_model.motion.states import motion_speeds, write_states

        try:
            u = motion_speeds(time, q, GIVEN[recording.source], info, params)
        except ValueError as exc:  # e.g. fewer than 3 frames: no speed to differentiate
            raise InputError(f"{STATES_OPTION} {states_path}: {exc}") from None
        write_states(states_path, time, q, u, info, metadata)
        if not isinstance(model, ModelInfo):
            write_analysis_files(Path(model), path, Path(states_path), time)
    return Conversion(path, motion, frames)
