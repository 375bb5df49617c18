"""The whole conversion: a recording CSV to a .mot file for the model of a build folder."""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meii_model import __version__
from meii_model.commands.motion.derivatives import (
    DEFAULT_WINDOW_SECONDS,
    MIN_SAMPLES,
    check_window,
    window_samples,
)
from meii_model.commands.motion.model_info import ModelInfo, load_model_info
from meii_model.commands.motion.mot_format import Progress, write_mot_blocks
from meii_model.commands.motion.recording import read_recording_blocks
from meii_model.commands.motion.solve import REPORT_ROWS, BadRow, Motion, Problem, solve_motion
from meii_model.commands.motion.states import auxiliary_values
from meii_model.errors import InputError
from meii_model.files import csv_input
from meii_model.files.output import create_temporary, remove_stale_temporaries
from meii_model.files.pipeline import ahead
from meii_model.files.reading import open_folder
from meii_model.params import DEFAULT, Params

#: The option that names the output in messages (``meii-model motion -o``).
OUTPUT_OPTION = "-o"
STATES_OPTION = "--states"


@dataclass(frozen=True, eq=False)
class Conversion:
    """What :func:`convert` did: the file, the frames written, the rows read and the first
    rows left out (with their reasons)."""

    path: Path
    frames: int
    rows: int
    skipped: int
    bad_rows: tuple[BadRow, ...]
    info: ModelInfo
    source: str
    ignored: tuple[str, ...]


#: Bytes of the recording read, solved and checked at a time (about 60,000 rows).
BLOCK_BYTES = csv_input.BLOCK_BYTES


@dataclass
class _Tally:
    """What the blocks seen so far add up to."""

    rows: int = 0
    frames: int = 0
    bad: int = 0
    first_bad: list = None  # BadRow, up to REPORT_ROWS
    latest: tuple[float, int, int] | None = None  # (time, row, line) of the latest finite time
    lowest: np.ndarray | None = None
    highest: np.ndarray | None = None


def _late_rows(motion: Motion, tally: _Tally) -> dict[int, str]:
    """Rows of a block whose time is not later than a time of an earlier block (the block's
    own check sees only itself): row -> reason."""
    if tally.latest is None:
        return {}
    time, row, line = tally.latest
    rec = motion.recording
    with np.errstate(invalid="ignore"):
        late = np.flatnonzero(rec.time <= time)
    keep = (Problem.NOT_FINITE, Problem.UNREADABLE)
    return {int(i): (f"time {rec.time[i]:.12g} s is not later than {time:.12g} s of row {row} "
                     f"(line {line}): time must increase")
            for i in late if motion.problem[i] not in keep}  # fmt: skip


def _add_block(motion: Motion, tally: _Tally, store, skip_bad: bool, where) -> None:
    rec = motion.recording
    late = _late_rows(motion, tally)
    problem = motion.problem.copy()
    problem[list(late)] = Problem.TIME
    ok = problem == Problem.NONE
    bad_index = np.flatnonzero(~ok)
    for i in bad_index[: max(0, REPORT_ROWS - len(tally.first_bad))]:
        reason = late.get(int(i)) or motion.reason(int(i))
        tally.first_bad.append(BadRow(tally.rows + int(i) + 1, int(rec.lines[i]), reason))
    if bad_index.size and not skip_bad:
        first = tally.first_bad[0]
        raise InputError(f"{where}: {first} (--skip-bad leaves bad rows out)")
    finite = np.flatnonzero(np.isfinite(rec.time))
    if finite.size:
        k = int(finite[np.argmax(rec.time[finite])])
        if tally.latest is None or rec.time[k] > tally.latest[0]:
            tally.latest = (float(rec.time[k]), tally.rows + k + 1, int(rec.lines[k]))
    table = np.column_stack([rec.time[ok], motion.q[ok],
                             auxiliary_values(motion.q[ok], motion.info)])  # fmt: skip
    if table.shape[0]:
        _check_time(where, table[:, 0])
        low, high = table.min(axis=0), table.max(axis=0)
        tally.lowest = low if tally.lowest is None else np.minimum(tally.lowest, low)
        tally.highest = high if tally.highest is None else np.maximum(tally.highest, high)
        store.write(np.ascontiguousarray(table).tobytes())
    tally.rows += len(rec)
    tally.frames += table.shape[0]
    tally.bad += int(bad_index.size)


#: The name of the frame store in the temporary folder when the .mot goes to standard output.
STDOUT_STORE = "meii-model-motion-stdout"


def _frame_store(out: Path) -> tuple[int, str]:
    """A new temporary file for the frames kept: beside the output (``-``: in the temporary
    folder, under :data:`STDOUT_STORE`), named ``.<name>.meii-tmp-<pid>-*`` and created with
    ``O_EXCL | O_NOFOLLOW``; one a killed run left under that name is removed first."""
    if str(out) == "-":
        folder, name = Path(tempfile.gettempdir()), STDOUT_STORE
    else:
        folder, name = out.parent, out.name
    where = f"{OUTPUT_OPTION} {out}"
    dir_fd = open_folder(folder, where)
    try:
        remove_stale_temporaries(folder, name, dir_fd)
        fd, temp = create_temporary(dir_fd, name)
    except OSError as exc:
        raise InputError(f"{where}: cannot write there ({exc.strerror})") from None
    finally:
        os.close(dir_fd)
    return fd, str(folder / temp)


def _count_rows(csv_path, source) -> int | None:
    """The rows of a recording (a first pass, for the progress bar); None for stdin."""
    if str(csv_path) == "-":
        return None
    return sum(len(block) for block in read_recording_blocks(csv_path, source, BLOCK_BYTES))


def _check_states_paths(csv_path: Path, out_path: Path, states_path: Path, setup: bool,
                        folders=()) -> None:  # fmt: skip
    """The states file and the analysis files may replace neither an input nor each other,
    nor lie inside the model's folder."""
    from meii_model.commands.motion.analysis_setup import check_analysis_paths

    csv_input.check_output(states_path, STATES_OPTION, folders=folders)
    if states_path.resolve() in {csv_path.resolve(), out_path.resolve()}:
        raise InputError(f"{STATES_OPTION} {states_path}: is the input or the -o file")
    if setup:
        check_analysis_paths(out_path, (csv_path, out_path, states_path))


def convert(
    csv_path: str | Path, model: str | Path | ModelInfo, out_path: str | Path,
    source: str | None = None, skip_bad: bool = False, params: Params = DEFAULT,
    progress: Progress | None = None, states_path: str | Path | None = None,
    window: float = DEFAULT_WINDOW_SECONDS,
) -> Conversion:  # fmt: skip
    """Convert a recording CSV into an OpenSim .mot file for the model of a build folder.

    A bad row raises InputError naming its row, line and reason, unless ``skip_bad``: then
    it is left out (:attr:`Conversion.bad_rows` lists the first). An output that cannot be
    written is refused before any work is done where that can be known (a folder, a folder
    that does not exist, a link, a device, an input), else when it is written; either is an
    InputError.

    Streamed in bounded memory: the recording is read, solved and checked block by block
    (:data:`BLOCK_BYTES`), the frames kept go to a temporary binary file beside the output,
    and the .mot is written from it (its header needs the number of frames first). The file
    is the one the whole recording solved at once gives.
    """
    inputs, folders = [csv_path], []
    if not isinstance(model, ModelInfo):
        folder = Path(model).parent if Path(model).name == "manifest.json" else Path(model)
        inputs.append(folder / "manifest.json")
        folders.append(folder)  # the build is an input: nothing is written inside it
    info = model if isinstance(model, ModelInfo) else load_model_info(model)
    out = csv_input.check_output(out_path, OUTPUT_OPTION, inputs=inputs, folders=folders)
    if states_path is not None:
        check_window(window)
        _check_states_paths(Path(csv_path), Path(out_path), Path(states_path),
                            not isinstance(model, ModelInfo), folders)  # fmt: skip
    if states_path is not None and not isinstance(model, ModelInfo):
        from meii_model.commands.motion.analysis_setup import build_osim

        try:  # the AnalyzeTool setup runs the build's .osim: refuse a build without it
            build_osim(Path(model))
        except InputError as exc:
            raise InputError(f"--states needs the build's .osim: {exc}") from None
    total = _count_rows(csv_path, source) if progress is not None else None
    tally = _Tally(first_bad=[])
    fd, store_path = _frame_store(out)
    recording = None
    try:
        with os.fdopen(fd, "wb") as store:
            solved = (solve_motion(block, info, params)  # the next block while this one is kept
                      for block in read_recording_blocks(csv_path, source, BLOCK_BYTES))
            for motion in ahead(solved):
                recording = motion.recording
                _add_block(motion, tally, store, skip_bad, csv_path)
                if progress is not None:
                    progress("solving", tally.rows, max(total or 0, tally.rows))
        if tally.frames == 0:
            raise InputError(f"{csv_path}: every row is bad; first: {tally.first_bad[0]}")
        samples = None
        if states_path is not None:  # the differentiator's window, before the .mot is written
            if tally.frames < MIN_SAMPLES:
                raise InputError(f"{STATES_OPTION} {states_path}: {tally.frames} frames: at "
                                 f"least {MIN_SAMPLES} are needed to differentiate")  # fmt: skip
            times = np.memmap(store_path, dtype=float, mode="r",
                              shape=(tally.frames, 1 + len(info.columns)))[:, 0].copy()
            samples = window_samples(times, window)
        metadata = {
            "model": info.robot_name or "unknown",
            "arm": info.arm or "unknown",
            "source": recording.source,
            "input": Path(csv_path).name,
            "skipped_rows": str(tally.bad),
            "units": "SI: time in s, revolute coordinates in rad, prismatic coordinates in m",
            "generator": f"meii-model {__version__} motion",
        }
        width = 1 + len(info.columns)

        def blocks():
            with open(store_path, "rb") as fh:
                while True:
                    table = np.fromfile(fh, dtype=float, count=ROWS_PER_WRITE * width)
                    if not table.size:
                        return
                    yield table.reshape(-1, width)

        ranges = list(zip(tally.lowest.tolist(), tally.highest.tolist(), strict=True))
        path = write_mot_blocks(out_path, blocks, tally.frames, ranges, info.columns, metadata,
                                progress, OUTPUT_OPTION, inputs=inputs,
                                folders=folders)  # fmt: skip
        if states_path is not None:  # streamed too: the speeds of a frame need its window
            _write_states(store_path, tally.frames, width, recording.source, info, params,
                          metadata, model, path, Path(states_path), samples,
                          folders)  # fmt: skip
    finally:
        Path(store_path).unlink(missing_ok=True)
    return Conversion(path, tally.frames, tally.rows, tally.bad, tuple(tally.first_bad), info,
                      recording.source, recording.ignored)  # fmt: skip


def _write_states(store_path, frames, width, source, info, params, metadata, model, path,
                  states_path, samples: int, folders) -> None:  # fmt: skip
    """Values and speeds (an OpenSim states file), and an AnalyzeTool setup beside the .mot,
    from the frames in the temporary binary file, block by block; the differentiator's window
    is ``samples`` frames (``--window`` seconds, as in ``meii-model dynamics``)."""
    from meii_model.commands.motion.analysis_setup import write_analysis_files
    from meii_model.commands.motion.solve import GIVEN
    from meii_model.commands.motion.states import speed_blocks, write_states_blocks

    def frames_from(start: int, stop: int) -> np.ndarray:
        with open(store_path, "rb") as fh:
            fh.seek(start * width * 8)
            return np.fromfile(fh, dtype=float, count=(stop - start) * width).reshape(-1, width)

    def blocks():
        yield from speed_blocks(frames_from, frames, GIVEN[source], info, params, ROWS_PER_WRITE,
                                samples)  # fmt: skip

    lowest = highest = None
    try:
        for table in blocks():  # a first pass for the ranges the writer's format needs
            low, high = table.min(axis=0), table.max(axis=0)
            lowest = low if lowest is None else np.minimum(lowest, low)
            highest = high if highest is None else np.maximum(highest, high)
    except ValueError as exc:  # e.g. time not increasing: no speed to differentiate
        raise InputError(f"{STATES_OPTION} {states_path}: {exc}") from None
    ranges = list(zip(lowest.tolist(), highest.tolist(), strict=True))
    write_states_blocks(states_path, blocks, frames, ranges, info, metadata, folders=folders)
    if not isinstance(model, ModelInfo):
        first, last = frames_from(0, 1)[0, 0], frames_from(frames - 1, frames)[0, 0]
        write_analysis_files(Path(model), path, states_path, np.array([first, last]))


#: Frames formatted and written at a time from the temporary binary file.
ROWS_PER_WRITE = 65_536


#: |time| (s) a motion file holds: a hundred years; 1e300 is a broken clock.
MAX_TIME = 3.2e9


def _check_time(csv_path, time: np.ndarray) -> None:
    if time.size and float(np.max(np.abs(time))) > MAX_TIME:
        k = int(np.argmax(np.abs(time)))
        raise InputError(f"{csv_path}: time = {time[k]:.6g} s at frame {k + 1}: beyond "
                         f"+-{MAX_TIME:g} s; allowed: seconds of a recording")  # fmt: skip
