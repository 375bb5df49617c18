"""Bounded work and memory for any input: deep nesting, huge numbers, body counts, windows,
picture sizes, long lines, endless devices and FIFOs are refused in one line, before the work
they would take (every case runs under the suite's hang deadline)."""

from __future__ import annotations

import os
import re

import pytest

from tests.hostile.conftest import refused, user_fifo, user_file

RECORDING = ("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m\n" + "".join(
    f"{t / 100:g},0,0,0.12,0.12,0.12\n" for t in range(5)))  # fmt: skip
DEEP_KEY = "a" + ".a" * 40_000 + " = 1\n"  # 80 kB: tomllib takes 29 s on it


TOML_FILES = {
    "a key 40,000 dotted levels deep": (DEEP_KEY, "nested deeper than 16"),
    "a table header 40,000 levels deep": ("[" + DEEP_KEY.split(" ")[0] + "]\n",
                                         "nested deeper than 16"),
    "a 400-digit integer": ("[passive]\ncart_x_m = 1" + "0" * 400 + "\n", "40 digits"),
    "a 5,000-digit integer": ("[passive]\ncart_x_m = 1" + "0" * 5000 + "\n", "40 digits"),
    "a 5,000-digit hex integer": ("[passive]\ncart_x_m = 0x" + "f" * 5000 + "\n", "40 digits"),
    "a 39-digit integer": ("[passive]\ncart_x_m = 1" + "0" * 38 + "\n", "outside the allowed"),
}  # fmt: skip


EVERY_READER = ("build", "couple --config", "couple --coupling")
TOML_RUNS = [(case, command) for case in TOML_FILES
             for command in (EVERY_READER if "40,000" in case or "5,000-digit" in case
                              else ("build",))]  # fmt: skip


@pytest.mark.parametrize(("case", "command"), TOML_RUNS)
def test_toml_files_are_bounded(sandbox, case, command):
    content, fragment = TOML_FILES[case]
    if command == "couple --coupling":
        content = content.replace("[passive]\ncart_x_m", "[cuffs.forearm]\nposition")
    path = user_file("s.toml", content)(sandbox)
    if command == "build":
        args = ["build", "--config", path, "--out", "new", "--formats", "srdf"]
    else:
        args = [*command.split(), path, "--out", "new"]
    refused(sandbox, *args, fragments=(fragment,))


def _manifest_text(pattern: str, replacement: str):
    """The build's manifest with the first match of ``pattern`` replaced (as text: json
    cannot write a 5,000-digit integer)."""

    def edit(sandbox) -> None:
        path = sandbox.root / "build" / "manifest.json"
        text, count = re.subn(pattern, replacement, path.read_text(), count=1)
        assert count == 1
        path.write_text(text)

    return edit


HUGE = "1" + "0" * 5000
MANIFEST_NUMBERS = {
    "subject a 400-digit integer": (r'"cart_x": 0\.0', '"cart_x": 1' + "0" * 400),
    "subject a 5,000-digit integer": (r'"cart_x": 0\.0', f'"cart_x": {HUGE}'),
    "range a 5,000-digit integer": (r'"range": \[\s*-3\.141592653589793',
                                    f'"range": [-{HUGE}'),
    "subject 1e400": (r'"cart_x": 0\.0', '"cart_x": 1e400'),
}  # fmt: skip
READERS = {
    "render": lambda s: ["render", "build", "-o", "user/p.png"],
    "dynamics": lambda s: ["dynamics", user_file("r.csv", RECORDING)(s), "--model", "build",
                           "-o", "user/f.sto"],
    "validate": lambda s: ["validate", "build", "--no-progress"],
    "motion": lambda s: ["motion", user_file("r.csv", RECORDING)(s), "--model", "build",
                         "-o", "user/t.mot"],
}  # fmt: skip


MANIFEST_RUNS = [(case, reader) for case in MANIFEST_NUMBERS
                 for reader in (READERS if case.startswith(("subject a 400", "range"))
                                else ("validate",))]  # fmt: skip


@pytest.mark.parametrize(("case", "reader"), MANIFEST_RUNS)
def test_huge_numbers_in_a_manifest_are_refused(sandbox, case, reader):
    _manifest_text(*MANIFEST_NUMBERS[case])(sandbox)
    fragment = "not a JSON number" if "e400" in case else "at most 40"
    refused(sandbox, *READERS[reader](sandbox), fragments=(fragment,))


def _human(bodies: int = 0, nan: bool = False) -> str:
    """A small OpenSim model (an arm's elbow joint), with ``bodies`` jointless bodies more, or a
    NaN in the elbow's translation."""
    extra = "".join(f'<Body name="b{k}"><mass>0.1</mass></Body>' for k in range(bodies))
    translation = "NaN -0.286273 -0.009595" if nan else "0.013144 -0.286273 -0.009595"
    return (
        '<OpenSimDocument Version="40000"><Model name="h"><BodySet><objects>'
        f'<Body name="humerus_r"><mass>2</mass></Body>{extra}</objects></BodySet>'
        '<JointSet><objects><PinJoint name="elbow_r"><coordinates>'
        '<Coordinate name="elbow_flex_r"><range>0 2.6</range></Coordinate></coordinates>'
        '<frames><PhysicalOffsetFrame name="humerus_r_offset">'
        f"<translation>{translation}</translation></PhysicalOffsetFrame></frames>"
        "</PinJoint></objects></JointSet></Model></OpenSimDocument>"
    )


COUPLE = {
    "a human model with 1,500 jointless bodies": (
        lambda s: ["--human", user_file("h.osim", _human(1500))(s)], "1501 body elements"),
    "NaN in the elbow's translation": (
        lambda s: ["--human", user_file("h.osim", _human(nan=True))(s)], "not a finite number"),
    "--human a FIFO": (lambda s: ["--human", user_fifo(s)], "is a FIFO"),
    "--human standard input": (lambda s: ["--human", "-"], "standard input"),
    "--config a FIFO": (lambda s: ["--config", user_fifo(s)], "is a FIFO"),
    "--coupling a FIFO": (lambda s: ["--coupling", user_fifo(s)], "is a FIFO"),
    "--config /dev/zero": (lambda s: ["--config", "/dev/zero"], "is a device"),
    "--coupling /dev/zero": (lambda s: ["--coupling", "/dev/zero"], "is a device"),
    "--config endless standard input": (lambda s: ["--config", "-"], "at most 1 MB"),
    "--elbow full-width digits": (lambda s: ["--elbow", "\uff19\uff10"], "ASCII"),
}  # fmt: skip


def test_a_human_model_beyond_its_size_limit_is_not_read(sandbox, monkeypatch):
    """The limit of a kind of file (64 MB for a human model), here lowered to 1 kB: a file
    above it is refused by its size, before a byte is read."""
    from meii_model.files import reading

    monkeypatch.setitem(reading.LIMITS, "human model", 1000)
    path = user_file("h.osim", _human(20))(sandbox)
    refused(sandbox, "couple", "--human", path, "--out", "new",
            fragments=("larger than any human model", "at most 1000 bytes"))  # fmt: skip


@pytest.mark.parametrize("case", list(COUPLE))
def test_couple_refuses_before_the_work(sandbox, case):
    make, fragment = COUPLE[case]
    stdin = b"# " + b"x" * (1 << 20) + b"\n" if case.endswith("standard input") else None
    refused(sandbox, "couple", *make(sandbox), "--out", "new", fragments=(fragment,),
            stdin=stdin)  # fmt: skip


ARGUMENTS = {
    "dynamics --window 1e308": (
        lambda s: ["dynamics", user_file("r.csv", RECORDING)(s), "--model", "build", "-o",
                   "user/f.sto", "--window", "1e308"], "at most 10"),
    "motion --states --window 1e308": (
        lambda s: ["motion", user_file("r.csv", RECORDING)(s), "--model", "build", "-o",
                   "user/t.mot", "--states", "user/t.sto", "--window", "1e308"], "at most 10"),
    "motion --states --window of 9,000 samples": (
        lambda s: ["motion", user_file("r.csv", RECORDING.replace("0.0", "0.00"))(s), "--model",
                   "build", "-o", "user/t.mot", "--states", "user/t.sto", "--window", "9"],
        "at most 1001 samples"),
    "dynamics --window nan": (
        lambda s: ["dynamics", user_file("r.csv", RECORDING)(s), "--model", "build", "-o",
                   "user/f.sto", "--window", "nan"], "positive number"),
    "render --size of 5,000 digits": (
        lambda s: ["render", "build", "--size", HUGE + "x100", "-o", "user/p.png"],
        "32 .. 8000 pixels"),
    "render --size Arabic-Indic digits": (
        lambda s: ["render", "build", "--size", "\u0668\u0660\u0660x100", "-o", "user/p.png"],
        "digits 0-9"),
    "validate --samples of 5,000 digits": (
        lambda s: ["validate", "build", "--samples", HUGE], "--samples"),
    "validate --seed of 5,000 digits": (lambda s: ["validate", "build", "--seed", HUGE],
                                        "--seed"),
    "render a 17 MB coupling.json": (
        lambda s: (os.mkdir(s.root / "user/c"),
                   os.truncate(user_file("c/coupling.json", "")(s), 17 << 20),
                   ["render", "user/c", "-o", "user/p.png"])[-1], "at most 16 MB"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(ARGUMENTS))
def test_arguments_beyond_any_use_are_refused(sandbox, case):
    make, fragment = ARGUMENTS[case]
    refused(sandbox, *make(sandbox), fragments=(fragment,))
    assert not (sandbox.root / "user" / "t.mot").exists()  # refused before the .mot


LONG_LINES = {
    "solve: a 128 kB non-numeric field": (
        "alpha_deg,beta_deg,xc_m\n" + "x" * (128 << 10) + ",0,0.1\n", "longer than 65536"),
    "solve: a 128 kB line without a line end": (
        "alpha_deg,beta_deg,xc_m\n0,0,0.1\n" + "1" * (128 << 10), "line 3: longer than"),
    "solve: no header in the first MB": ("#" * (2 << 20) + "\n", "no header in the first"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(LONG_LINES))
def test_a_long_line_is_refused_before_it_is_held(sandbox, case):
    content, fragment = LONG_LINES[case]
    path = user_file("in.csv", content)(sandbox)
    refused(sandbox, "solve", "--input", path, "--output", "user/o.csv", fragments=(fragment,))


def test_a_long_line_in_a_recording_is_refused(sandbox):
    long_line = "0.9," + "0" * (128 << 10) + ",0,0.12,0.12,0.12\n"
    path = user_file("r.csv", RECORDING + long_line)(sandbox)
    refused(sandbox, "motion", path, "--model", "build", "-o", "user/t.mot",
            fragments=("line 7: longer than",))  # fmt: skip
