"""The ``hrisim`` command line.

Its own commands are here; the others are the command-line front ends of the packages
(``hrisim.fmus.cli``, ``hrisim.analysis.cli``, ...), imported only when one of them runs, so
that ``hrisim --help`` imports nothing but click.  Each command imports what it needs when it
runs.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import time
from pathlib import Path

import click

from .core.errors import DiagramError, SimulationError
from .core.exits import EXIT_FAILED, EXIT_INVALID, EXIT_UNTRUSTED, exit_on_sigterm
from .core.exits import fail as _fail
from .core.options import out_option

SUBCOMMANDS = {
    "analyze": ("hrisim.analysis.cli", "analyze", "Linear analysis of DIAGRAM: poles, modes, "
                "impedance damping, observer bandwidth."),
    "design-damping": ("hrisim.analysis.cli", "design_damping", "Design K_d = 2 zeta "
                       "sqrtm(M(q_design) K_p) (report eq. 6) and list the modes."),
    "cache": ("hrisim.cache_cli", "cache", "Show or clear hrisim's caches (compiled CasADi "
              "functions, exported FMUs, unit conversions); set HRISIM_CACHE to move them, "
              "HRISIM_CACHE_MB to bound the compiled functions."),
    "fmu": ("hrisim.fmus.cli", "fmu", "Export the arm plant or a diagram as an FMI 2.0 or 3.0 "
            "FMU; check FMU files."),
    "ssp": ("hrisim.fmus.ssp.cli", "ssp", "Exchange systems of FMUs as SSP 1.0 or 2.0 archives "
            "(OMSimulator, Dymola, Simulink and others)."),
    "sweep": ("hrisim.studies.cli", "sweep", "Run SOURCE (a diagram, or a study file naming "
              "one) over a space of parameters and noise seeds; one row of metrics per point."),
    "optimize": ("hrisim.optimize.cli", "optimize", "Find the parameters of SOURCE (a "
                 "diagram, or a problem file naming one) that minimise or maximise a metric "
                 "subject to constraints; write optimization.json, the verifying run at the "
                 "optimum, a convergence plot and index.html."),
    "compare": ("hrisim.view.cli", "compare_command", "Compare the signals of two result "
                "directories: max and RMS of B - A per signal."),
    "view": ("hrisim.view.cli", "view_command", "Write one self-contained HTML page of "
             "interactive plots of the runs in RUN_DIRS, or of one study directory that "
             "'hrisim sweep' wrote."),
    "animate": ("hrisim.view.cli", "animate_command", "Animate the arm of the run in RUN_DIR "
                "as a stick figure from its logged q."),
}
"""The commands of the packages: name -> (module, attribute, the summary ``hrisim --help``
shows without importing the module; the first paragraph of the command's own help)."""


def _load(diagram, variant, sets):
    from .core.diagram import load

    try:
        return load(diagram, variant, list(sets))
    except DiagramError as exc:
        _fail(exc, EXIT_INVALID)


def _variant_names(diagram) -> list[str]:
    """The names under the ``variants:`` of the diagram file ``diagram`` (none when it
    cannot be read: the command's own error says why)."""
    from .core.yamlio import YamlInputError, load_yaml

    try:
        data = load_yaml(Path(diagram))
    except (OSError, YamlInputError, TypeError):
        return []
    variants = data.get("variants") if isinstance(data, dict) else None
    return [str(name) for name in variants] if isinstance(variants, dict) else []


def _variant_value(ctx, param, value):
    """Refuse an option name taken as the variant: ``--variant --t-end 1``."""
    if value is not None and value.startswith("-"):
        raise click.BadParameter(f"needs the name of a variant, not {value!r}")
    return value


class _DiagramCommand(click.Command):
    """A command of one DIAGRAM: a variant's name given as a second argument gets the hint
    to write ``--variant NAME``; ``--variant`` without a name lists the variants."""

    def parse_args(self, ctx, args):
        given = list(args)  # parsing consumes args
        try:
            return super().parse_args(ctx, args)
        except click.UsageError as exc:
            extra = [a for a in given if not a.startswith("-")]
            names = _variant_names(ctx.params.get("diagram") or (extra[0] if extra else ""))
            wrong = next((a for a in extra[1:] if a in names), None)
            if "unexpected extra argument" in exc.message and wrong:
                exc.message += f"; to choose the variant {wrong}, write --variant {wrong}"
            elif "name of a variant" in exc.message and names:
                exc.message += f"; the diagram's variants are {', '.join(names)}"
            raise


variant_option = click.option("--variant", "-v", callback=_variant_value,
                              help="name of one of the diagram's variants")
set_option = click.option("--set", "sets", multiple=True, metavar="BLOCK.PARAM=VALUE",
                          help="override a parameter (repeatable; also inside subsystems)")


class _Commands(click.Group):
    """The ``hrisim`` group: a diagram that would run untrusted code exits 3 from any
    command, with what would run, where it is named and how to trust it.  The commands of
    :data:`SUBCOMMANDS` are imported when they are asked for."""

    def list_commands(self, ctx):
        return sorted({*self.commands, *SUBCOMMANDS})

    def get_command(self, ctx, cmd_name):
        if cmd_name in SUBCOMMANDS and cmd_name not in self.commands:
            module, attribute, _ = SUBCOMMANDS[cmd_name]
            command = getattr(importlib.import_module(module), attribute)
            _add_trust_option(command)
            self.add_command(command, cmd_name)
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx, formatter):
        """The command list with each command's first paragraph in full (wrapped, never cut
        short with '...')."""
        rows = []
        for name in self.list_commands(ctx):
            if name not in self.commands:
                rows.append((name, SUBCOMMANDS[name][2]))
                continue
            command = self.commands[name]
            if not command.hidden:
                rows.append((name, summary(command)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def invoke(self, ctx):
        from .core.outputs import OutputPathError, OutputWriteError
        from .core.trust import TrustFileError, UntrustedCode

        try:
            return super().invoke(ctx)
        except UntrustedCode as exc:
            _fail(exc, EXIT_UNTRUSTED)
        except (TrustFileError, OutputPathError) as exc:
            _fail(exc, EXIT_INVALID)
        except OutputWriteError as exc:  # nothing partial is left; the earlier file is kept
            _fail(exc, EXIT_FAILED)


def summary(command: click.Command) -> str:
    """The first paragraph of ``command``'s help on one line (its short help if it has one)."""
    text = command.short_help or inspect.cleandoc(command.help or "")
    return " ".join(text.split("\n\n")[0].split())


def _grant(ctx, param, value):
    if value:
        from .core.trust import Trust, granted

        ctx.with_resource(granted(Trust(True, (), "--trust")))


def _trust_option() -> click.Option:
    return click.Option(["--trust"], is_flag=True, expose_value=False, is_eager=True,
                        callback=_grant, help="let the diagram import Python and load FMUs "
                        "(also HRISIM_TRUST=1, or 'hrisim trust DIR')")


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="hrisim")
def main():
    """hrisim: block-diagram co-simulation of robots that work next to people."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        click.secho(f"warning: {message}", fg="yellow", err=True)

    warnings.showwarning = show
    exit_on_sigterm()  # every command unwinds: partial folders and temporary files go


@main.command(cls=_DiagramCommand)
@click.argument("diagram", type=click.Path(dir_okay=False))
@variant_option
@set_option
@click.option("--t-end", help="end time, e.g. 5 or '5 s'")
@click.option("--method", help="solver: auto, cvodes, casadi-rk4, scipy, rk4, euler")
@click.option("--step", help="fixed step, e.g. '1 ms'")
@click.option("-o", "--out", "out_dir", type=click.Path(file_okay=False),
              help="result directory (default out/<diagram>[-<variant>])")
@click.option("--no-plots", is_flag=True, help="do not draw the diagram's plots")
@click.option("--log", "log_all", type=click.Choice(["all"]), help="log every output port")
@click.option("--compile", "compile_native", is_flag=True,
              help="run the CasADi functions as native code built by $CC (cached; see "
                   "'hrisim cache')")
def run(diagram, variant, sets, t_end, method, step, out_dir, no_plots, log_all,
        compile_native):
    """Simulate DIAGRAM and write signals.npz, signals.csv, manifest.json and plots.

    The result appears in OUT only when complete; a failed run leaves an earlier complete
    result in place and writes its manifest beside it.
    """
    from .core.resultdir import OutputBusy, OutputLock, claim
    from .core.units import UnitError, parse

    for option, value in (("--t-end", t_end), ("--step", step)):
        try:
            if value is not None and not float(parse(value, "s")) > 0:
                raise UnitError(f"{value} is not a positive time")
        except UnitError as exc:
            _fail(Exception(f"{option} {value}: {exc}; give a time such as 5 or '2 ms'"),
                  EXIT_INVALID)
    d = _load(diagram, variant, sets)
    out = Path(out_dir or Path("out") / (Path(diagram).stem + (f"-{variant}" if variant else "")))
    from .core.paths import name_problem

    if name_problem(out) is not None:
        _fail(Exception(f"--out: {name_problem(out)}; give another folder"), EXIT_INVALID)
    lock = OutputLock(out)
    try:
        lock.__enter__()
    except OutputBusy as exc:
        _fail(exc, EXIT_FAILED)
    except OSError as exc:
        _fail(Exception(f"--out {out}: cannot write there ({exc.strerror or exc})"),
              EXIT_FAILED)
    from .core.compiled import compile_mode

    try:
        claim(out, "run")  # before anything runs: a folder that is not a run is refused
        with compile_mode(compile_native):
            _run_into(d, diagram, variant, out, t_end, method, step, log_all, no_plots)
    finally:
        lock.__exit__()


def _run_into(d, diagram, variant, out, t_end, method, step, log_all, no_plots) -> None:
    from .core.outputs import OutputPathError, write
    from .core.resultdir import failure_directory
    from .core.results import atomic_directory, manifest
    from .core.units import UnitError

    start = time.perf_counter()
    try:
        result = d.simulate(t_end=t_end, method=method, step=step, log=log_all)
    except (DiagramError, UnitError) as exc:  # bad input: nothing has run
        _fail(exc, EXIT_INVALID)
    except (SimulationError, ValueError) as exc:
        import json

        target = failure_directory(out)
        try:
            with atomic_directory(target) as tmp:
                write(tmp / "manifest.json", json.dumps(
                    manifest(d, d.settings, "failed", str(exc), time.perf_counter() - start),
                    indent=2))
            where = f"the failed run's manifest is in {target}" + (
                f"; the complete result in {out} is kept" if target != out else "")
        except OSError as write_error:
            where = f"its manifest could not be written either ({write_error.strerror})"
        _fail(Exception(f"{exc}\n({where})"), EXIT_FAILED)
    result.wall_time = time.perf_counter() - start
    try:
        result.write(out, plots=not no_plots)
    except OutputPathError as exc:  # nothing was written
        _fail(Exception(f"{diagram}: plots: {exc}"), EXIT_INVALID)
    except OSError as exc:
        _fail(Exception(f"could not write the result to {out}: "
                        f"{exc.strerror or exc}; nothing was written there (an earlier "
                        "result is kept); free some space there or choose another --out"),
              EXIT_FAILED)
    click.echo(f"{diagram}{' --variant ' + variant if variant else ''}: "
               f"{len(result.time)} samples to t = {result.time[-1]:g} s with "
               f"{result.method} in {result.wall_time:.2f} s -> {out}")
    _warn_limits(result.limits())


def _warn_limits(limits: dict) -> None:
    """A warning on stderr for each rated limit the run passed, and each it could not check."""
    from .core.limits import limit_text

    for record in limits["exceeded"]:
        click.secho("warning:", fg="yellow", bold=True, err=True, nl=False)
        click.echo(" " + limit_text(record), err=True)
    if limits["unchecked"]:
        click.secho("warning:", fg="yellow", bold=True, err=True, nl=False)
        click.echo(" rated limits not checked: " + "; ".join(
            f"{port} ({why})" for port, why in limits["unchecked"].items()), err=True)
    if limits.get("unrated"):
        click.echo("note: no rated limit (the model gives none, so none is checked): " + ", ".join(
            f"{port}[{', '.join(map(str, elements))}]"
            for port, elements in limits["unrated"].items()), err=True)


@main.command(cls=_DiagramCommand)
@click.argument("diagram", type=click.Path(dir_okay=False))
@variant_option
@set_option
def check(diagram, variant, sets):
    """Validate DIAGRAM; print its connections, execution order, sample rates and the files
    it reads outside its folder.  Exits 0 when valid, 2 when invalid, 3 when its code is not
    trusted (nothing is imported; everything else is checked)."""
    from .core.describe import describe_diagram
    from .core.reads import recording
    from .core.trust import UntrustedCode

    folder = Path(diagram).resolve().parent
    try:
        with recording(folder) as outside:
            d = _load(diagram, variant, sets)
    except UntrustedCode as exc:
        click.echo(f"{diagram}: everything but its code is valid; {exc}\n--trust would also "
                   "import these modules or load these FMUs and check the blocks that use them")
        click.echo(_outside_text(folder, outside))
        sys.exit(EXIT_UNTRUSTED)
    click.echo(describe_diagram(d))
    click.echo(_outside_text(folder, outside))


def _outside_text(folder: Path, files: list[Path]) -> str:
    if not files:
        return f"files read outside {folder}: none"
    return "\n  ".join([f"files read outside {folder}:", *map(str, files)])


@main.command()
@click.argument("name", required=False)
def blocks(name):
    """List the block types, or show NAME in full."""
    from .core.describe import describe_block_type, list_block_types
    from .core.registry import resolve
    from .core.trust import decide

    if name is None:
        click.echo(list_block_types())
        return
    try:
        here = Path.cwd()  # a module path names a module of this folder, or an installed one
        click.echo(describe_block_type(resolve(name, decide().allows(here), here)))
    except KeyError as exc:
        _fail(Exception(exc.args[0]), EXIT_INVALID)


@main.command(cls=_DiagramCommand)
@click.argument("diagram", type=click.Path(dir_okay=False))
@variant_option
@set_option
@out_option("output", "picture file (.svg or .png)", old=("--output",),
            type=click.Path(dir_okay=False))
def graph(diagram, variant, sets, output):
    """Draw DIAGRAM as a picture: blocks, ports, wires, subsystems and sample rates."""
    from .core.drawing import draw_diagram

    if output is None:
        raise click.UsageError("Missing option '-o' / '--out': the picture file to write, "
                               "e.g. -o diagram.svg")
    d = _load(diagram, variant, sets)
    if Path(output).suffix.lower() not in (".svg", ".png"):
        _fail(Exception(f"{output}: the picture must be .svg or .png"), EXIT_INVALID)
    engine = draw_diagram(d, output)
    click.echo(f"{output} (drawn with {engine})")


@main.command(name="reproduce")
@click.option("-o", "--out", "out_dir", default="out/report", show_default=True,
              type=click.Path(file_okay=False), help="directory for the figures and index.html")
@click.option("--diagrams", "diagrams", type=click.Path(file_okay=False, exists=True),
              help="folder of the scenario diagrams (default: the repository's diagrams/)")
@click.option("--workers", type=click.IntRange(min=1),
              help="processes that run the scenarios  [default: the cores; 1: this process]")
def reproduce_command(out_dir, diagrams, workers):
    """Run every scenario of the report's section 3; write figures and index.html."""
    from .report import DIAGRAMS, reproduce

    if diagrams is None and not DIAGRAMS.is_dir():
        _fail(Exception(f"{DIAGRAMS}: the report's diagrams are not there: they come with a "
                        "clone of the repository, not with the installed package. Run "
                        "reproduce from a clone (pip install -e .), or give --diagrams FOLDER "
                        "with a copy of the repository's diagrams/"), EXIT_INVALID)
    try:
        summary = reproduce(out_dir, Path(diagrams) if diagrams else DIAGRAMS, workers)
    except DiagramError as exc:
        _fail(exc, EXIT_INVALID)
    except SimulationError as exc:
        _fail(exc, EXIT_FAILED)
    click.echo(f"{len(summary['figures'])} figures in {summary['total_time_s']} s -> "
               f"{Path(out_dir) / 'index.html'}")


@main.command(name="trust")
@click.argument("folder", required=False, type=click.Path(file_okay=False))
@click.option("--remove", is_flag=True, help="take FOLDER off the list instead")
def trust_command(folder, remove):
    """Let the diagrams in FOLDER (and below) import Python and load FMUs; with --remove, stop
    trusting it; without FOLDER, list the trusted folders."""
    from .core.trust import (
        add_trusted_folder,
        remove_trusted_folder,
        trust_file,
        trusted_folders,
    )

    if folder is None:
        if remove:
            raise click.UsageError("--remove needs the FOLDER to take off the list")
        folders = trusted_folders()
        click.echo(f"{trust_file()}: " + ("\n  ".join(["", *folders]) if folders
                                          else "no trusted folders"))
        return
    if remove:
        path = remove_trusted_folder(folder)
        click.echo(f"no longer trusted: {Path(folder).resolve()}; the list is {path}")
        return
    if not Path(folder).is_dir():
        raise click.UsageError(f"{folder} is not a folder; give the folder of the diagrams to "
                               "trust")
    path = add_trusted_folder(folder)
    click.echo(f"trusted: {Path(folder).resolve()} (its diagrams may import Python and load "
               f"FMUs); the list is {path}")


NO_CODE = {"trust", "cache"}
"""The commands that load no diagram and import no code: they have no ``--trust``."""


def _add_trust_option(command: click.Command) -> None:
    """``--trust`` on ``command`` and on each of its subcommands (but those of
    :data:`NO_CODE`)."""
    if command.name in NO_CODE:
        return
    command.params.append(_trust_option())
    for sub in getattr(command, "commands", {}).values():
        _add_trust_option(sub)


_add_trust_option(main)

if __name__ == "__main__":
    main()
