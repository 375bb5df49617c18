"""The parameters are the paper's, digit for digit (Table 5, Section 4, Tables 1-2)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from meii_model.params import ANATOMICAL, DEFAULT, MASS_PROPERTIES, TABLE2

KIN = DEFAULT.kin


def _table5(paper: str) -> dict[str, str]:
    """Rows "| a_0 | 0.5 | m |" of Table 5 as printed."""
    block = paper[paper.index("Table 5: Kinematic Parameter Values") :]
    block = block[: block.index("$$q' =")]
    rows = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and re.fullmatch(r"-?[0-9.]+", cells[1]):
            rows[cells[0]] = cells[1]
    return rows


def _symbol_to_field(symbol: str) -> str:
    # "a_0" -> a0, "a_{41}" -> a41, "α_5" -> alpha5
    name = symbol.replace("α", "alpha").replace("{", "").replace("}", "").replace("_", "")
    return name


def test_table5_numeric_values_exactly_as_printed(paper_text):
    rows = _table5(paper_text)
    assert len(rows) == 16, rows  # every numeric row; a56, alpha12, ... are symbolic
    for symbol, printed in rows.items():
        field = _symbol_to_field(symbol)
        assert getattr(KIN, field) == float(printed), (symbol, printed)


def test_table5_symbolic_values():
    assert KIN.alpha12 == 20 * math.pi / 180
    assert KIN.alpha13 == 5 * math.pi / 180
    assert KIN.a56 == pytest.approx(-0.0003834, abs=1e-16)  # errata 7: negative


_FRAME_HEADINGS = {
    "3": "Frame 3, Exo Upper Arm", "4": "Frame 4, Exo Forearm", "4'": "Frame 4', Exo Counterweight",
    "5": "Frame 5, Exo Wrist Base", "6": "Frame 6, Exo Wrist Slider 1",
    "7": "Frame 7, Exo Wrist Slider 2", "8": "Frame 8, Exo Wrist Slider 3",
    "9": "Frame 9, Exo Wrist Rail 1", "10": "Frame 10, Exo Wrist Rail 2",
    "11": "Frame 11, Exo Wrist Rail 3", "13": "Frame 13, Exo Wrist Ring",
    "14": "Frame 14, Exo Handle",
}  # fmt: skip


@pytest.mark.parametrize("frame", sorted(_FRAME_HEADINGS))
def test_section4_mass_properties_exactly_as_printed(paper_text, frame):
    start = paper_text.index(_FRAME_HEADINGS[frame])
    nxt = [paper_text.find(h, start + 1) for h in _FRAME_HEADINGS.values()]
    nxt = [i for i in nxt if i > start] + [paper_text.index("Modified DH Parameters")]
    block = paper_text[start : min(nxt)]
    mass = float(re.search(r"m_\{?\d+'?\}?\s*&?=\s*([0-9.]+)", block).group(1))
    props = MASS_PROPERTIES[frame]
    assert props.mass == mass
    com = re.search(r"P\}?_\{[^}]*COM\}\s*&?=\s*\\begin\{bmatrix\}(.*?)\\end", block, re.S)
    com_values = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", com.group(1))]
    assert list(props.com) == com_values
    inertia = re.search(r"I_\{?\d+'?\}?\s*&?=\s*\\begin\{bmatrix\}(.*?)\\end", block, re.S)
    values = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", inertia.group(1))]
    assert np.array_equal(props.printed_inertia, np.array(values).reshape(3, 3))


def test_tables_1_and_2():
    assert TABLE2["elbow"].viscous == 0.1215  # spot checks; all rows: test_tables_1_to_4_as_printed
    assert TABLE2["forearm"].static_friction == 0.139
    assert TABLE2["wrist_deviation"].inertia == 0.0033
    assert ANATOMICAL["elbow"].torque == 7.35
    assert ANATOMICAL["wrist_flexion"].rom_deg == 65
    assert ANATOMICAL["forearm"].plus_extreme_deg == 90


def test_frames_without_mass_properties():
    # errata 16: frame 12 has none; frames 0-2 are the world, the base and the base block
    assert set(MASS_PROPERTIES) == {"3", "4", "4'", "5", "6", "7", "8", "9", "10", "11", "13", "14"}


def _hardware_rows(text: str) -> dict[str, list[str]]:
    """Rows "| elbow flexion/extension | q6 | -91.5 deg .. +3.0 deg | 250 deg/s | 10 N m |"."""
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[1].startswith("q"):
            rows[cells[1].split()[0]] = cells[2:]
    return rows


def _quantity(text: str) -> float:
    """'-91.5 deg' -> rad, '0.4 m/s' -> 0.4, '250 deg/s' -> rad/s, '10 N m' -> 10."""
    value = float(text.split()[0].replace("+", ""))
    return math.radians(value) if "deg" in text else value


def test_actuated_limits_are_the_hardware_facts_as_printed(hardware_text):
    from meii_model.params import ACTUATED

    names = {"q6": ["elbow_flexion"], "q8": ["forearm_pronation"], "q12": ["rail1_translation"],
             "q13": ["rail2_translation"], "q14": ["rail3_translation"]}  # fmt: skip
    rows = _hardware_rows(hardware_text)
    assert set(rows) == set(names)
    for q, (position, velocity, effort) in rows.items():
        lower, upper = (_quantity(p.strip()) for p in position.split(".."))
        for name in names[q]:
            lim = ACTUATED[name]
            assert (lim.lower, lim.upper) == (lower, upper), name
            assert lim.velocity == _quantity(velocity) and lim.effort == _quantity(effort), name


def test_solver_conventions_are_the_labs(hardware_text):
    solver = DEFAULT.solver
    assert "theta = pi/4 (x3), l = 0.1305 m (x3)" in hardware_text
    assert (solver.guess_theta, solver.guess_l, solver.guess_xc) == (math.pi / 4, 0.1305, 0.0923)
    assert "Tolerance 1e-12 on |psi|, at most 10 iterations" in hardware_text
    assert (solver.tolerance, solver.max_iterations) == (1e-12, 10)
    assert "l1 = l2 = l3 = 0.12 m" in hardware_text and solver.neutral_rail == 0.12
    assert "0.050 .. 0.1305 m" in hardware_text and solver.rail_hard_stop == (0.050, 0.1305)


def _paper_table(paper: str, title: str) -> list[list[str]]:
    block = paper[paper.index(title):]
    rows = []
    for line in block.splitlines()[1:]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not set(cells[0]) <= set("-"):
                rows.append(cells)
        elif rows:
            break
    return rows[1:]  # without the header


def test_tables_1_to_4_as_printed(paper_text):
    from meii_model.params import POSITION_BANDWIDTH_HZ

    order = ["elbow", "forearm", "wrist_flexion", "wrist_deviation"]
    table1 = _paper_table(paper_text, "Table 1: MAHI Exo-II ROM and Torque Output")
    table2 = _paper_table(paper_text, "Table 2: MAHI Exo-II Dynamic Model Parameter Estimation")
    table3 = _paper_table(paper_text, "Table 3: MAHI Exo-II Closed-loop Control")
    table4 = _paper_table(paper_text, "Table 4: MAHI Exo-II Closed-loop Control")
    for key, r1, r2, r3, r4 in zip(order, table1, table2, table3, table4, strict=True):
        assert (ANATOMICAL[key].rom_deg, ANATOMICAL[key].torque) == (float(r1[1]), float(r1[2]))
        dyn = TABLE2[key]
        assert (dyn.static_friction, dyn.inertia, dyn.viscous) == tuple(map(float, r2[1:4]))
        assert POSITION_BANDWIDTH_HZ[key] == float(r3[1])
        # "Full Extension (-90°)", "Pronation ($+90^\circ$)": the value in the parentheses
        extremes = tuple(float(re.search(r"[-+]?\d+(?:\.\d+)?", cell.split("(")[-1]).group())
                         for cell in r4[1:3])  # fmt: skip
        assert (ANATOMICAL[key].minus_extreme_deg, ANATOMICAL[key].plus_extreme_deg) == extremes
