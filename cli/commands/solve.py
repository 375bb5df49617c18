"""``meii-model solve``: the RPS wrist for one pose, or for every pose of a CSV file."""

from __future__ import annotations

import json
import math

import click

from meii_model.errors import InputError
from meii_model_cli.commands._common import NUMBER, summary


@click.command("solve")
@click.option("--alpha", type=NUMBER, metavar="DEG",
              help="Wrist flexion/extension alpha, in degrees.")
@click.option("--beta", type=NUMBER, metavar="DEG",
              help="Wrist radial/ulnar deviation beta, in degrees.")
@click.option("--xc", type=NUMBER, metavar="M", help="Ring position xc along the forearm, in m.")
@click.option("--rails", type=NUMBER, nargs=3, metavar="L1 L2 L3",
              help="Rail lengths l1 l2 l3, in m (forward kinematics).")
@click.option("--input", "input_path", type=click.Path(dir_okay=False),
              help="CSV of poses: alpha_deg,beta_deg,xc_m | alpha_rad,beta_rad,xc_m | "
                   "l1_m,l2_m,l3_m, optional time column.")
@click.option("--output", "output_path", type=click.Path(dir_okay=False),
              help="CSV to write with --input (SI units, one row per pose).")
@click.option("--json", "as_json", is_flag=True, help="Print the solution as JSON, SI units.")
def command(alpha, beta, xc, rails, input_path, output_path, as_json):
    """Solve the 3-RPS wrist (Section 2.2 of the paper).

    Give the wrist pose (--alpha, --beta in deg, --xc in m: inverse kinematics), or the rail
    lengths (--rails in m: forward kinematics, the working assembly mode), or a CSV file.
    Prints the 12 RPS variables and q9..q17 of the serial chain.
    """
    from meii_model.kinematics.rps import FORWARD, solve_rps
    from meii_model.kinematics.serial_map import serial_from_rps

    pose = (alpha, beta, xc)
    modes = [any(v is not None for v in pose), bool(rails), input_path is not None]
    if sum(modes) != 1:
        raise InputError("give exactly one of: --alpha/--beta/--xc, --rails, --input")
    if input_path is not None:
        return _solve_csv(input_path, output_path)
    if output_path is not None:
        raise InputError("--output goes with --input")
    if rails:
        sol = solve_rps(list(rails), given=FORWARD)
    else:
        missing = [n for n, v in zip(("--alpha", "--beta", "--xc"), pose, strict=True) if v is None]
        if missing:
            raise InputError(f"missing {', '.join(missing)} (give --alpha DEG --beta DEG --xc M)")
        sol = solve_rps([math.radians(alpha), math.radians(beta), xc])
    result = _as_dict(sol, serial_from_rps(sol.q)[0])
    click.echo(json.dumps(result, indent=2, sort_keys=False) if as_json else _as_text(result))


def _solve_csv(input_path, output_path):
    from meii_model.commands.pose_csv import solve_file

    if output_path is None:
        raise InputError("--input needs --output FILE")
    done = solve_file(input_path, output_path)  # checks --output before any work
    poses = "pose" if done.rows == 1 else "poses"
    summary(f"solved {done.rows} {poses} into {output_path}: {done.rows - done.not_ok} ok, "
               f"{done.not_ok} not ok (see the status column); worst residual "
               f"{done.worst_residual:.3g} m", err=str(output_path) == "-")  # fmt: skip


def _as_dict(sol, serial) -> dict:
    from meii_model.kinematics.rps import VARIABLES

    return {
        "rps": {name: float(v) for name, v in zip(VARIABLES, sol.q[0], strict=True)},
        "serial": {f"q{k}": float(v) for k, v in zip(range(9, 18), serial, strict=True)},
        "iterations": int(sol.iterations[0]),
        "residual": float(sol.residual[0]),
    }


def _as_text(result: dict) -> str:
    from meii_model.kinematics.rps import VARIABLE_UNITS
    from meii_model.kinematics.serial import COORDINATES

    lines = ["RPS variables (Eq. 4):"]
    lines += [_line(name, value, VARIABLE_UNITS[name]) for name, value in result["rps"].items()]
    lines.append("Serial coordinates:")
    lines += [_line(name, value, COORDINATES[int(name[1:]) - 1].unit)
              for name, value in result["serial"].items()]  # fmt: skip
    lines.append(f"iterations {result['iterations']}, residual {result['residual']:.3g} m")
    return "\n".join(lines)


def _line(name: str, value: float, unit: str) -> str:
    """One value in its SI unit; an angle also in degrees."""
    from meii_model.commands.number_text import format_number

    text = f"  {name:<7} {format_number(value, '+.9f')} {unit}"
    degrees = format_number(math.degrees(value), "+.6f")
    return text + f"  ({degrees} deg)" if unit == "rad" else text
