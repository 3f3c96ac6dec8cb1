"""Sections of ``hrisim analyze``: one per kind of controller or observer found in a diagram.

Each builder takes a :class:`~hrisim.analysis.sections.common.Context` and returns a
:class:`~hrisim.analysis.sections.common.Section` (text, tables, figures and the numbers
behind them), or None when the diagram has nothing for it to analyse.
"""

from .common import Context, Section

__all__ = ["BUILDERS", "Context", "Section"]


def _linear(ctx):
    from .linear import linear_section

    return linear_section(ctx)


def _joint(ctx):
    from .joint import joint_section

    return joint_section(ctx)


def _impedance(ctx):
    from .impedance import impedance_section

    return impedance_section(ctx)


def _observer(ctx):
    from .observer import observer_section

    return observer_section(ctx)


BUILDERS = {"": _linear, "JointPD": _joint, "CartesianImpedance": _impedance,
            "MomentumObserver": _observer}
"""Block type -> section builder, in the order the sections appear ("": every diagram)."""
