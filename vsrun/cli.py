"""The ``vsrun`` command line (Typer)."""

from __future__ import annotations

import typer

from vsrun import __version__

app = typer.Typer(
    name="vsrun",
    help="Image-moment visual servoing with safe human-robot interaction: run, sweep, inspect, view.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"vsrun {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """vsrun: experiment runner for IBVS with safe interaction."""


def main() -> None:
    app()
