"""What a refusal says: one line, the true reason (a FIFO is not "no such file"), the
offending value cut to a readable length and escaped (no raw ESC or BEL reaches the
terminal), digits of other scripts named; what is accepted as documented (a UTF-8
byte-order mark in TOML, old Mac CR-only and Windows CSV line ends); a standard output that
cannot be written."""

from __future__ import annotations

import errno
import io
import json
import sys

import pytest

from meii_model_cli.main import MESSAGE_LIMIT, main
from tests.hostile.conftest import invoke, refused, user_fifo, user_file

POSES = "alpha_deg,beta_deg,xc_m\n0,0,0.1\n5,-5,0.09\n"
RECORDING = ("time,elbow_rad,forearm_rad,l1_m,l2_m,l3_m\n" + "".join(
    f"{t / 100:g},0,0,0.12,0.12,0.12\n" for t in range(5)))  # fmt: skip


TRUE_REASONS = {
    "couple --config a FIFO": (lambda s: ["couple", "--config", user_fifo(s), "--out", "n"],
                               "is a FIFO"),
    "couple --human a FIFO": (lambda s: ["couple", "--human", user_fifo(s), "--out", "n"],
                              "is a FIFO"),
    "couple --coupling a FIFO": (lambda s: ["couple", "--coupling", user_fifo(s), "--out", "n"],
                                 "is a FIFO"),
    "couple --config missing": (lambda s: ["couple", "--config", "user/no.toml", "--out", "n"],
                                "no such file"),
    "build --config a FIFO": (lambda s: ["build", "--config", user_fifo(s), "--out", "n"],
                              "is a FIFO"),
    "solve --input a FIFO read as a pipe, empty": (
        lambda s: ["solve", "--input", "/dev/null", "--output", "user/o.csv"], "is a device"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(TRUE_REASONS))
def test_the_true_reason(sandbox, case):
    make, fragment = TRUE_REASONS[case]
    line = refused(sandbox, *make(sandbox), fragments=(fragment,))
    assert "no such file" not in line or fragment == "no such file"


LONG = "x" * 900_000
CUT_AND_ESCAPED = {
    "a 900 kB TOML value": (user_file("s.toml", f'[passive]\ncart_x_m = "{LONG}"\n'), "s.toml"),
    "a 100 kB TOML key": (user_file("s.toml", f'[passive]\n"{LONG[:100_000]}" = 1\n'), "s.toml"),
    "ESC and BEL in a TOML key": (user_file("s.toml", '[passive]\n"\\u001b[31m\\u0007" = 1\n'),
                                  "s.toml"),
    "ESC in a TOML table name": (user_file("s.toml", '["\\u001b]0;title\\u0007"]\nx = 1\n'),
                                 "s.toml"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CUT_AND_ESCAPED))
def test_values_are_cut_and_escaped(sandbox, case):
    make, _ = CUT_AND_ESCAPED[case]
    line = refused(sandbox, "build", "--config", make(sandbox), "--out", "n",
                   fragments=("s.toml",))  # fmt: skip
    assert len(line) <= MESSAGE_LIMIT + len("meii-model: error: ")
    assert line.isprintable(), repr(line)  # no ESC, no BEL, no other control character
    if "ESC" in case:
        assert "\\x1b" in line
    else:
        assert "more characters" in line


@pytest.mark.parametrize("where", ["--pose", "solve CSV", "motion CSV", "motion header"])
def test_long_and_control_values_from_other_inputs(sandbox, where):
    value = "\x1b[2J\x07" + "y" * 5000
    if where == "--pose":
        args = ["render", "build", "--pose", f"elbow={value}", "-o", "user/p.png"]
    elif where == "solve CSV":
        args = ["solve", "--input", user_file("i.csv", f"alpha_deg,beta_deg,xc_m\n{value},0,0.1\n")(
            sandbox), "--output", "user/o.csv"]  # fmt: skip
    elif where == "motion CSV":
        args = ["motion", user_file("r.csv", RECORDING.replace("0.01,0", f"0.01,{value}"))(sandbox),
                "--model", "build", "-o", "user/t.mot"]
    else:
        args = ["motion", user_file("r.csv", f"time,{value}\n0,1\n")(sandbox), "--model", "build",
                "-o", "user/t.mot"]
    line = refused(sandbox, *args)
    assert line.isprintable() and len(line) <= MESSAGE_LIMIT + 20, line[:200]


OTHER_DIGITS = {
    "solve CSV, full-width": (lambda s: ["solve", "--input", user_file(
        "i.csv", "alpha_deg,beta_deg,xc_m\n\uff11,0,0.1\n")(s), "--output", "user/o.csv"]),
    "solve CSV, Arabic-Indic": (lambda s: ["solve", "--input", user_file(
        "i.csv", "alpha_deg,beta_deg,xc_m\n\u0661,0,0.1\n")(s), "--output", "user/o.csv"]),
    "motion CSV, Arabic-Indic": (lambda s: ["motion", user_file(
        "r.csv", RECORDING.replace("0.01,0", "0.01,\u0660"))(s), "--model", "build", "-o",
        "user/t.mot"]),
    "solve --alpha full-width": (lambda s: ["solve", "--alpha", "\uff11", "--beta", "0",
                                            "--xc", "0.1"]),
    "solve --rails Arabic-Indic": (lambda s: ["solve", "--rails", "0.12", "0.12",
                                              "\u0660.\u0661\u0662"]),
    "--pose full-width": (lambda s: ["render", "build", "--pose", "elbow=\uff11\uff10", "-o",
                                     "user/p.png"]),
    "--window Arabic-Indic": (lambda s: ["dynamics", user_file("r.csv", RECORDING)(s), "--model",
                                         "build", "-o", "user/f.sto", "--window", "\u0661"]),
    "--samples full-width": (lambda s: ["validate", "build", "--samples", "\uff11\uff10"]),
}  # fmt: skip


@pytest.mark.parametrize("case", list(OTHER_DIGITS))
def test_digits_of_other_scripts_are_refused_by_name(sandbox, case):
    refused(sandbox, *OTHER_DIGITS[case](sandbox), fragments=("ASCII 0-9",))


# --------------------------------------------------------------------------------------
# Accepted as documented.


def test_a_toml_byte_order_mark_is_accepted(sandbox):
    config = user_file("s.toml", b"\xef\xbb\xbf[passive]\ncart_x_m = 0.25\n")(sandbox)
    result = invoke("build", "--config", config, "--out", "n", "--formats", "srdf")
    assert result.exit_code == 0, result.stderr
    manifest = json.loads((sandbox.root / "n" / "manifest.json").read_text())
    assert manifest["subject"]["cart_x"] == 0.25


@pytest.mark.parametrize("ends", ["\r", "\r\n"])
def test_cr_only_and_windows_csv_line_ends_read_as_line_feeds(sandbox, ends):
    plain = invoke("solve", "--input", user_file("lf.csv", POSES)(sandbox), "--output", "-")
    other = invoke("solve", "--input", user_file("o.csv", POSES.replace("\n", ends))(sandbox),
                   "--output", "-")  # fmt: skip
    assert plain.exit_code == other.exit_code == 0, other.stderr
    assert other.stdout == plain.stdout and len(plain.stdout.splitlines()) == 3


def test_a_cr_only_recording_converts_as_its_lf_twin(sandbox):
    outputs = []
    for name, text in (("lf.csv", RECORDING), ("cr.csv", RECORDING.replace("\n", "\r"))):
        result = invoke("motion", user_file(name, text)(sandbox), "--model", "build", "-o", "-")
        assert result.exit_code == 0, result.stderr
        outputs.append(result.stdout.replace("cr.csv", "lf.csv"))
    assert outputs[0] == outputs[1]


def test_a_cr_only_line_error_names_its_line(sandbox):
    bad = POSES.replace("5,-5", "5,x").replace("\n", "\r")
    refused(sandbox, "solve", "--input", user_file("cr.csv", bad)(sandbox), "--output",
            "user/o.csv", fragments=("line 3", "'x' is not a number"))  # fmt: skip


# --------------------------------------------------------------------------------------
# A standard output that cannot be written (as >/dev/full).


class _Full(io.RawIOBase):
    """A stream that refuses every write, as /dev/full does."""

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")


def _run_to_full(monkeypatch, capsys, *args) -> tuple[int, str]:
    capsys.readouterr()
    monkeypatch.setattr(sys, "stdout", io.TextIOWrapper(io.BufferedWriter(_Full())))
    with pytest.raises(SystemExit) as stop:
        main([str(a) for a in args])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return stop.value.code, err


def test_version_to_a_full_stdout_is_one_line(monkeypatch, capsys):
    code, err = _run_to_full(monkeypatch, capsys, "--version")
    assert code == 2
    assert err.splitlines() == ["meii-model: error: cannot write to standard output (No space "
                                "left on device)"]  # fmt: skip


def test_a_product_on_a_full_stdout_is_an_error(monkeypatch, capsys):
    code, err = _run_to_full(monkeypatch, capsys, "solve", "--alpha", "0", "--beta", "0",
                             "--xc", "0.1")  # fmt: skip
    assert code == 2 and err.startswith("meii-model: error: cannot write to standard output")
    assert len(err.splitlines()) == 1


def test_a_complete_build_whose_summary_is_lost_succeeds_with_a_warning(tmp_path, monkeypatch,
                                                                        capsys):  # fmt: skip
    """The build is in place: exit 0, one warning line saying the summary was lost."""
    monkeypatch.chdir(tmp_path)
    code, err = _run_to_full(monkeypatch, capsys, "build", "--out", "b", "--formats", "srdf")
    assert code == 0
    assert err.splitlines() == ["meii-model: warning: the summary could not be written to "
                                "standard output (No space left on device); the work itself "
                                "is done"]  # fmt: skip
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["manifest.json",
                                                                  "meii_exo.srdf"]
