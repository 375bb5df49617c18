"""validate's passive drop (MuJoCo against OpenSim) across the subject range: both arms,
shoulder abduction -86..86 deg, the cart's rotation, the slide, the counterweight and the
handle at their extremes, and a subject drawn at random. Only the drop check runs, over a
short drop (``validate_build(checks=("drop",), drop_duration=...)``): the same rows, the
same tolerances (the README's example runs the whole second: tests/cli/test_examples.py)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meii_model.commands.build import build
from meii_model.validate import validate_build
from meii_model.writers import WriteOptions

pytestmark = pytest.mark.slow

#: Simulated seconds of the sweep's drops: the wrist falls onto its rails' stops by 0.06 s
#: and rebounds (benchmarks/bench_sim.py and the README's example run the whole second).
DURATION = 0.12
#: The extremes of the passive settings (SI), each with its arm.
EXTREMES = [
    ("right", {"shoulder_abduction": math.radians(86.0), "cart_rotation": math.pi,
               "slide_height": 0.6, "counterweight": 0.15, "handle_position": 0.05}),
    ("left", {"shoulder_abduction": math.radians(-86.0), "cart_rotation": -math.pi,
              "slide_height": 0.0, "counterweight": 0.0, "handle_position": -0.05}),
]  # fmt: skip
#: Simulated seconds of the per-rail build's drops: two laws that differ off the reference
#: pose part after the wrist lands (measured at 20 deg: 0.14 mm at 0.12 s, 4.6 mm at 0.5 s).
RAILS_DURATION = 0.5
KEYS = {"shoulder_abduction": "shoulder_abduction_deg", "cart_rotation": "cart_rotation_deg",
        "slide_height": "slide_height_m", "counterweight": "counterweight_m",
        "handle_position": "handle_position_m"}  # fmt: skip


def drop_rows(tmp_path, arm: str, settings_si: dict[str, float], wrist_friction: str = "exact",
              duration: float = DURATION):  # fmt: skip
    """The drop rows of validating a build (the .osim and the MJCF) for these settings."""
    lines = ["[passive]"]
    for name, value in settings_si.items():
        shown = math.degrees(value) if KEYS[name].endswith("_deg") else value
        lines.append(f"{KEYS[name]} = {shown!r}")
    config = tmp_path / "subject.toml"
    config.write_text("\n".join(lines) + "\n")
    folder = build(arm, subject_path=config, out=tmp_path / arm, formats="osim,mjcf",
                   options=WriteOptions(wrist_friction=wrist_friction)).out_dir  # fmt: skip
    report = validate_build(folder, samples=1, checks=("drop",), drop_duration=duration)
    rows = [c for c in report.checks if c.group == "drop"]
    assert len(rows) == 6  # gap, two stop rows, warnings, and the two comparisons
    return rows


def assert_the_engines_agree(rows) -> None:
    failed = [f.message for row in rows for f in row.failures]
    assert not failed, failed
    comparisons = [row for row in rows if "~ osim/opensim" in row.name]
    assert len(comparisons) == 2 and all(row.worst <= row.tolerance for row in comparisons)


@pytest.mark.parametrize(("arm", "values"), EXTREMES)
def test_the_drop_agrees_at_the_extremes_of_the_passive_settings(tmp_path, arm, values):
    assert_the_engines_agree(drop_rows(tmp_path, arm, values))


@pytest.mark.parametrize("arm", ["right", "left"])
def test_a_rails_build_drops_alike_away_from_the_reference_pose(tmp_path, arm):
    """``--wrist-friction rails`` at 20 deg of abduction, where the rails move together:
    the .osim and the MJCF carry the same per-rail law, so the drops agree."""
    values = {"shoulder_abduction": math.radians(20.0)}
    assert_the_engines_agree(drop_rows(tmp_path, arm, values, wrist_friction="rails",
                                       duration=RAILS_DURATION))  # fmt: skip


@settings(max_examples=1, deadline=None)
@given(arm=st.sampled_from(["right", "left"]),
       abduction=st.floats(math.radians(-86.0), math.radians(86.0)),
       cart=st.floats(-math.pi, math.pi), slide=st.floats(0.0, 0.6),
       counterweight=st.floats(0.0, 0.15), handle=st.floats(-0.05, 0.05))  # fmt: skip
def test_the_drop_agrees_for_a_subject_drawn_from_the_range(tmp_path_factory, arm, abduction,
                                                           cart, slide, counterweight, handle):
    values = {"shoulder_abduction": abduction, "cart_rotation": cart, "slide_height": slide,
              "counterweight": counterweight, "handle_position": handle}  # fmt: skip
    assert_the_engines_agree(drop_rows(tmp_path_factory.mktemp("drawn"), arm, values))
