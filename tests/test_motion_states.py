"""``meii-model motion --states``: the files beside the motion never replace someone's."""

from __future__ import annotations

import pytest

from meii_model.errors import InputError
from meii_model.model import build_model
from meii_model.motion import convert, model_info
from meii_model.motion.analysis_setup import analysis_paths
from tests.conftest import REPO

TRIAL = REPO / "examples" / "trial_encoders.csv"


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    from meii_model.build import build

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
    assert header[0] == "time" and len(header) == 1 + 36 + 1
    assert not any(p.exists() for p in analysis_paths(mot))


def test_a_build_without_the_osim_is_refused_before_any_work(tmp_path):
    from meii_model.build import build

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
