"""``meii-model motion --states``: the files beside the motion never replace someone's."""

from __future__ import annotations

import pytest

from meii_model.commands.motion import convert, model_info
from meii_model.commands.motion.analysis_setup import analysis_paths
from meii_model.errors import InputError
from meii_model.robot.model import build_model
from meii_model.robot.physics import wrist_values
from tests.conftest import REPO

TRIAL = REPO / "examples" / "trial_encoders.csv"


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    from meii_model.commands.build import build

    return build("right", out=tmp_path_factory.mktemp("states") / "b", formats="osim").out_dir


def test_a_file_beside_the_motion_that_meii_model_did_not_write_is_kept(build_dir, tmp_path):
    mot = tmp_path / "trial.mot"
    setup = analysis_paths(mot)[1]
    setup.write_text("my own AnalyzeTool setup\n")
    with pytest.raises(InputError, match="not written by meii-model"):
        convert(TRIAL, build_dir, mot, states_path=tmp_path / "s.sto")
    assert setup.read_text() == "my own AnalyzeTool setup\n"
    assert not mot.exists()  # refused before any work


def test_its_own_files_are_replaced_and_inputs_never(build_dir, tmp_path):
    mot, states = tmp_path / "trial.mot", tmp_path / "s.sto"
    convert(TRIAL, build_dir, mot, states_path=states)
    convert(TRIAL, build_dir, mot, states_path=states)  # again: its own files
    assert all(p.is_file() for p in analysis_paths(mot))
    with pytest.raises(InputError, match="--states"):
        convert(TRIAL, build_dir, mot, states_path=TRIAL)
    with pytest.raises(InputError, match="--states"):
        convert(TRIAL, build_dir, mot, states_path=mot)


def test_a_model_in_memory_gets_the_states_without_a_setup(tmp_path):
    info = model_info(build_model("right"))
    mot, states = tmp_path / "trial.mot", tmp_path / "s.sto"
    convert(TRIAL, info, mot, states_path=states)
    text = states.read_text().splitlines()
    header = text[text.index("endheader") + 1].split("\t")
    # the values and speeds of q1..q18 and of the wrist body's six coordinates
    assert header[0] == "time" and len(header) == 1 + 2 * (18 + 6)
    assert not any(p.exists() for p in analysis_paths(mot))


def test_a_build_without_the_osim_is_refused_before_any_work(tmp_path):
    from meii_model.commands.build import build

    urdf_only = build("right", out=tmp_path / "b", formats="urdf").out_dir
    mot = tmp_path / "trial.mot"
    with pytest.raises(InputError, match="--states needs the build's .osim"):
        convert(TRIAL, urdf_only, mot, states_path=tmp_path / "s.sto")
    assert not mot.exists()


def test_too_short_a_recording_for_speeds_is_one_line(tmp_path):
    short = tmp_path / "short.csv"
    short.write_text("\n".join(TRIAL.read_text().splitlines()[:3]) + "\n")  # two frames
    info = model_info(build_model("right"))
    with pytest.raises(InputError, match="--states .*at least 3"):
        convert(short, info, tmp_path / "s.mot", states_path=tmp_path / "s.sto")
    assert not (tmp_path / "s.mot").exists()  # refused before the .mot was written


@pytest.mark.parametrize("rows", [1, 12, 40])
def test_speeds_streamed_in_blocks_are_those_of_the_whole_motion(tmp_path, rows):
    import numpy as np

    from meii_model.commands.motion import read_recording, solve_motion
    from meii_model.commands.motion.solve import GIVEN
    from meii_model.commands.motion.states import motion_speeds, speed_blocks

    info = model_info(build_model("right"))
    motion = solve_motion(read_recording(TRIAL), info)
    table = np.column_stack([motion.recording.time, motion.q])
    given = GIVEN[motion.recording.source]
    whole = motion_speeds(table[:, 0], table[:, 1:], given, info)
    parts = list(speed_blocks(lambda a, b: table[a:b], len(table), given, info, rows=rows))
    assert len(parts) > 1
    streamed = np.concatenate(parts)
    assert np.array_equal(streamed[:, :19], table)
    assert np.array_equal(streamed[:, 19:25], wrist_values(motion.q))  # the wrist body's
    assert np.array_equal(streamed[:, 25:49], whole)


def test_the_streamed_states_file_is_the_one_written_in_memory(tmp_path):
    import numpy as np

    from meii_model.commands.motion import read_recording, solve_motion
    from meii_model.commands.motion.derivatives import DEFAULT_WINDOW_SECONDS, window_samples
    from meii_model.commands.motion.solve import GIVEN
    from meii_model.commands.motion.states import motion_speeds, write_states

    info = model_info(build_model("right"))
    motion = solve_motion(read_recording(TRIAL), info)
    time, q = motion.recording.time, motion.q
    window = window_samples(time, DEFAULT_WINDOW_SECONDS)  # the window dynamics uses too
    whole = motion_speeds(time, q, GIVEN[motion.recording.source], info, window=window)
    write_states(tmp_path / "memory.sto", time, q, whole, info)
    convert(TRIAL, info, tmp_path / "s.mot", states_path=tmp_path / "s.sto")

    def body(path):
        text = path.read_text()
        return text[text.index("endheader"):]

    assert np.all(motion.ok)
    assert body(tmp_path / "s.sto") == body(tmp_path / "memory.sto")


@pytest.mark.parametrize("seconds", [0.02, 0.2])
def test_the_window_is_in_seconds_as_for_the_dynamics(tmp_path, seconds):
    import numpy as np

    from meii_model.commands.motion import read_recording, solve_motion
    from meii_model.commands.motion.derivatives import window_samples
    from meii_model.commands.motion.solve import GIVEN
    from meii_model.commands.motion.states import motion_speeds

    info = model_info(build_model("right"))
    motion = solve_motion(read_recording(TRIAL), info)
    time = motion.recording.time
    expected = motion_speeds(time, motion.q, GIVEN[motion.recording.source], info,
                             window=window_samples(time, seconds))  # fmt: skip
    convert(TRIAL, info, tmp_path / "s.mot", states_path=tmp_path / "s.sto", window=seconds)
    text = (tmp_path / "s.sto").read_text()
    table = np.loadtxt(text[text.index("endheader") :].splitlines()[2:])
    assert np.allclose(table[:, 25:49], expected, rtol=1e-12, atol=1e-12)
    other = convert(TRIAL, info, tmp_path / "o.mot", states_path=tmp_path / "o.sto")
    assert other.frames == len(time)
    assert (tmp_path / "o.sto").read_text() != text  # the window reaches the speeds
