"""``meii-model example``: the example inputs, for an installed meii-model too."""

from __future__ import annotations

from pathlib import Path

import click

from meii_model.files.output import atomic_write
from meii_model.files.resources import EXAMPLES, example_bytes
from meii_model_cli.commands._common import Choice

#: What each example is for, as listed by ``meii-model example`` alone.
USES = {
    "subject": "subject settings: meii-model build --config subject.toml",
    "poses": "wrist poses: meii-model solve --input poses.csv",
    "trial_encoders": "a 2 s recording of the encoders: meii-model motion trial_encoders.csv",
}


@click.command(name="example")
@click.argument("name", required=False, type=Choice(tuple(EXAMPLES)))
@click.option(
    "-o",
    "--output",
    "output",
    type=click.Path(dir_okay=False, path_type=Path),
    default="-",
    show_default=True,
    help="File to write (- for standard output).",
)
def command(name: str | None, output: Path) -> None:
    """Print an example input file that ships with meii-model, e.g.

        meii-model example subject > subject.toml

    NAME is one of subject (examples/subject.toml of the repository), poses (poses.csv) or
    trial_encoders (trial_encoders.csv). Without NAME, lists them."""
    if name is None:
        for key, filename in EXAMPLES.items():
            click.echo(f"{key:15s} {filename:19s} {USES[key]}")
        return
    atomic_write(output, example_bytes(name), "-o")  # a file: beside it, then renamed
    if str(output) != "-":
        click.echo(f"wrote {output}")
