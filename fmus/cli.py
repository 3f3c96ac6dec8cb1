"""``hrisim fmu``: export the planar arm plant as an FMU, and check FMUs.

The group is added to the ``hrisim`` command line with ``main.add_command(fmu)``.
"""

from __future__ import annotations

import re
import sys

import click

EXIT_INVALID = 2


def _fail(message: str, code: int = EXIT_INVALID) -> None:
    click.secho("error:", fg="red", bold=True, err=True, nl=False)
    click.echo(" " + message, err=True)
    sys.exit(code)


def _quantity(text: str, unit: str, option: str):
    from hrisim.core.units import UnitError, parse

    try:
        return parse(text, unit)
    except UnitError as exc:
        _fail(f"{option} {text}: {exc} (write e.g. '[-60, -30, 20] deg' or 0.5)")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def fmu():
    """Export the arm plant as an FMI 2.0 FMU; check FMU files."""


@fmu.command()
@click.argument("source")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="the .fmu file to write")
@click.option("--friction", default="0", show_default=True,
              help="viscous joint friction in N*m*s/rad (one value, or '[f1, f2, f3]')")
@click.option("--q0", default="0", show_default=True,
              help="initial joint angles in rad, or with a unit: '[-60, -30, 20] deg'")
@click.option("--qdot0", default="0", show_default=True, help="initial joint rates in rad/s")
@click.option("--step", default="1 ms", show_default=True,
              help="internal RK4 step of the co-simulation interface")
def export(source, output, friction, q0, qdot0, step):
    """Export the plant of robot SOURCE (planar3, planarN or a robot YAML file) as OUTPUT.

    The FMU has Model Exchange and Co-Simulation, states q and qdot, inputs tau and
    tau_ext, outputs q, qdot, x, xdot, m_kin and w, and the robot parameters and the
    friction as tunable parameters.
    """
    from hrisim.blocks.robot.params import load_robot

    from .export import export_fmu
    from .plant import plant_fmu_spec

    try:
        params = load_robot(source)
    except ValueError as exc:
        _fail(str(exc))
    values = {
        "friction": _quantity(friction, "N*m*s/rad", "--friction"),
        "q0": _quantity(q0, "rad", "--q0"),
        "qdot0": _quantity(qdot0, "rad/s", "--qdot0"),
    }
    cs_step = _quantity(step, "s", "--step")
    if cs_step.size != 1 or not float(cs_step) > 0:
        _fail(f"--step {step}: give one positive step, e.g. '1 ms'")
    try:
        spec = plant_fmu_spec(params, cs_step=float(cs_step), **values)
    except ValueError as exc:
        _fail(str(exc))
    try:
        path = export_fmu(spec, output)
    except RuntimeError as exc:
        _fail(str(exc), 1)
    click.echo(f"{path}: {spec.model_name}, {params.n} joints, "
               f"{path.stat().st_size / 1024:.1f} KB")


@fmu.command()
@click.argument("file", type=click.Path(dir_okay=False))
def check(file):
    """Validate FILE and list its interfaces, variables and problems (without running it).

    Exits with 1 when problems are found and 2 when FILE cannot be read as an FMU.
    """
    from .inspect import FmuError, describe_fmu

    try:
        text = describe_fmu(file)
    except FmuError as exc:
        _fail(str(exc))
    click.echo(text)
    found = re.search(r"^problems: (\d+)$", text, re.MULTILINE)
    if found is None or int(found[1]):
        sys.exit(1)
