"""The ``leafwind`` command line: parse, call the API, report.

Anything the CLI does, the Python API does too; this module only turns arguments into API
calls, shows progress, and turns a :class:`~leafwind.errors.LeafwindError` (or a usage
error) into one line on stderr and exit status 1, with no traceback and no output file.

Heavy imports (matplotlib, moderngl, ffmpeg) happen inside the commands that need them,
so ``leafwind --help`` stays fast.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import click
import typer

from leafwind import __version__
from leafwind.errors import LeafwindError

app = typer.Typer(
    name="leafwind",
    help="Leaves that move naturally in wind: noise, meshes, poses, renders and exports.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"leafwind {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Show the version."),
    ] = False,
) -> None:
    """Leaves that move naturally in wind."""


def fail(message: str) -> None:
    """Raise the error the CLI reports as one line with exit status 1."""
    raise LeafwindError(message)


# --------------------------------------------------------------------------- noise
@app.command("noise")
def noise_cmd(
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Output file: .npy or .csv.")
    ],
    method: Annotated[str, typer.Option(help="mpd, sra, spectral or exact.")] = "mpd",
    beta: Annotated[float | None, typer.Option(help="Spectral exponent β (1 < β < 3).")] = None,
    hurst: Annotated[float | None, typer.Option(help="Hurst exponent H (β = 2H + 1).")] = None,
    levels: Annotated[
        int, typer.Option(help="Levels: each series has 2**levels + 1 samples.")
    ] = 12,
    count: Annotated[int, typer.Option(help="Number of independent series.")] = 1,
    sigma: Annotated[float, typer.Option(help="Standard deviation of X(1).")] = 1.0,
    seed: Annotated[int | None, typer.Option(help="Random seed (default: fresh entropy).")] = None,
    periodic: Annotated[bool, typer.Option("--periodic", help="Make each series loop.")] = False,
    dtype: Annotated[str, typer.Option(help="float64 or float32.")] = "float64",
    plot: Annotated[
        Path | None, typer.Option(help="Also write a PNG: series and log-log PSD.")
    ] = None,
) -> None:
    """Generate 1/f^β noise (fractional Brownian motion) and report its fitted β and H."""
    from leafwind.noise import cli_support

    cli_support.run_noise(
        output=output, method=method, beta=beta, hurst=hurst, levels=levels, count=count,
        sigma=sigma, seed=seed, periodic=periodic, dtype=dtype, plot=plot,
    )


# ---------------------------------------------------------------- entry point
def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status (used by the console script)."""
    try:
        app(args=argv, standalone_mode=False)
    except LeafwindError as exc:
        typer.echo(f"leafwind: error: {exc}", err=True)
        return 1
    except click.exceptions.Abort:
        typer.echo("leafwind: interrupted", err=True)
        return 130
    except KeyboardInterrupt:
        typer.echo("leafwind: interrupted", err=True)
        return 130
    except click.exceptions.Exit as exc:
        return int(exc.exit_code or 0)
    except click.ClickException as exc:
        typer.echo(f"leafwind: error: {exc.format_message()}", err=True)
        return 1
    return 0


def _console() -> None:  # pragma: no cover - thin wrapper
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    _console()
