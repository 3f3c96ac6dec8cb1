"""``hrisim compare``: two runs side by side, with exit codes fit for regression tests."""

from __future__ import annotations

import sys

import click

EXIT_WITHIN, EXIT_EXCEEDED, EXIT_BAD_INPUT = 0, 1, 2


def _bad_input(exc: Exception) -> None:
    from ..cli import _fail

    _fail(exc, EXIT_BAD_INPUT)


@click.command(name="compare")
@click.argument("run_a", type=click.Path())
@click.argument("run_b", type=click.Path())
@click.option("--signals", "signal_names", multiple=True, metavar="NAME",
              help="signal to compare, e.g. robot.q (repeatable, or comma-separated; "
                   "default: every signal both runs log)")
@click.option("--tol", type=float, default=0.0, show_default=True,
              help="largest allowed max |B-A|, in each signal's own unit")
@click.option("--resample", is_flag=True,
              help="compare runs on different time grids on the union grid (linear "
                   "interpolation, within the span both cover)")
@click.option("-o", "--plot", "plot_path", type=click.Path(dir_okay=False),
              default="compare.png", show_default=True, help="overlay picture (.png, .svg)")
@click.option("--no-plot", is_flag=True, help="do not draw the overlay")
def compare_command(run_a, run_b, signal_names, tol, resample, plot_path, no_plot):
    """Compare the signals of two result directories: max and RMS of B - A per signal.

    Exits 0 when every difference is within --tol, 1 when one exceeds it, 2 for bad input
    (a missing, incomplete or failed run, an unknown signal, different time grids without
    --resample).
    """
    from .compare import CompareError, compare, draw_overlay, table
    from .rundir import RunDirError, read_run

    if not tol >= 0:
        _bad_input(ValueError(f"--tol {tol}: give a tolerance >= 0"))
    names = [n.strip() for text in signal_names for n in text.split(",") if n.strip()]
    try:
        a, b = read_run(run_a), read_run(run_b)
        result = compare(a, b, names, resample)
    except (RunDirError, CompareError) as exc:
        _bad_input(exc)
    grid = (f"union grid of {len(result.time)} samples (linear interpolation)"
            if result.resampled else f"common grid of {len(result.time)} samples")
    click.echo(f"A = {run_a}\nB = {run_b}\n{grid}, t = {result.time[0]:g} .. "
               f"{result.time[-1]:g} s\n")
    click.echo(table(result, tol))
    if not no_plot:
        draw_overlay(result, "A", "B", plot_path)
        click.echo(f"\noverlay: {plot_path}")
    exceeded = [d.name for d in result.differences if not d.within(tol)]
    if exceeded:
        click.echo(f"exceeds --tol {tol:g}: {', '.join(exceeded)}", err=True)
        sys.exit(EXIT_EXCEEDED)
