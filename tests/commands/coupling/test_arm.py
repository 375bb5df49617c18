"""The embedded arm: de Leva's segments scaled by the subject's [body], written for OpenSim;
the subject file's [body] table."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.commands.coupling.arm import DE_LEVA_MALE, REFERENCE_HEIGHT, segments, write_arm
from meii_model.commands.coupling.human import read_human
from meii_model.errors import InputError
from meii_model.robot.subject import BodySize, load_subject, load_subject_file


def test_segments_scale_lengths_with_height_and_masses_with_body_mass():
    small, large = segments(BodySize(1.5, 50.0)), segments(BodySize(1.9, 100.0))
    for name in DE_LEVA_MALE:
        assert large[name].length / small[name].length == pytest.approx(1.9 / 1.5)
        assert large[name].mass / small[name].mass == pytest.approx(2.0)
        # inertia ~ m L^2
        assert np.allclose(large[name].inertia / small[name].inertia, 2.0 * (1.9 / 1.5) ** 2)


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_written_arm_has_the_table_s_lengths_and_masses(tmp_path, side):
    size = BodySize(1.80, 80.0)
    path = tmp_path / "arm.osim"
    write_arm(path, side, size)
    human = read_human(path, side)
    seg = segments(size)
    assert human.upper_arm_length == pytest.approx(seg["upper_arm"].length, abs=1e-12)
    assert human.forearm_length == pytest.approx(seg["forearm"].length, abs=1e-12)
    assert human.distal_mass == pytest.approx(seg["forearm"].mass + seg["hand"].mass)
    assert seg["upper_arm"].length == pytest.approx(0.2817 * 1.80 / REFERENCE_HEIGHT)
    # The left arm is the mirror image of the right through z = 0.
    right = tmp_path / "right.osim"
    write_arm(right, "right", size)
    mirrored = read_human(right, "right")
    flip = np.array([1.0, 1.0, -1.0])
    assert np.allclose(human.grip_point, mirrored.grip_point * (flip if side == "left" else 1))


def test_the_body_table_is_checked_and_accepted_by_build(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text("[passive]\nslide_height_m = 0.3\n[body]\nheight_m = 1.62\nmass_kg = 58.5\n")
    settings, size = load_subject_file(good)
    assert size == BodySize(1.62, 58.5)
    assert load_subject(good) == settings and settings.slide_height == 0.3
    for text, key in (("[body]\nheight_m = 175.0\n", "body.height_m = 175"),
                      ("[body]\nmass = 70.0\n", "unknown key body.mass"),
                      ("[body]\nmass_kg = 'x'\n", "body.mass_kg = 'x'")):  # fmt: skip
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(InputError, match=key.replace(".", r"\.")):
            load_subject(bad)


@settings(max_examples=3, deadline=None)
@given(st.floats(1.46, 1.95))
def test_the_exo_fits_the_embedded_arm_of_any_stature_its_handle_reaches(height):
    import tempfile
    from pathlib import Path

    from meii_model.commands.coupling.couple import couple

    with tempfile.TemporaryDirectory() as folder:
        config = Path(folder) / "subject.toml"
        config.write_text(f"[body]\nheight_m = {height!r}\nmass_kg = 70.0\n")
        report = couple(None, "right", config=config, out=Path(folder) / "out").report
    assert report["grip_offset_m"]["length"] < 1e-6
    assert report["misalignment"]["pro_sup"]["distance_m"] < 1e-7


def test_a_stature_beyond_the_handle_s_travel_is_refused(tmp_path):
    from meii_model.commands.coupling.couple import couple

    config = tmp_path / "subject.toml"
    config.write_text("[body]\nheight_m = 2.1\n")
    with pytest.raises(InputError, match=r"embedded arm \(\[body\] height_m = 2.1\).*"
                                         "handle_position"):
        couple(None, "right", config=config, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()
