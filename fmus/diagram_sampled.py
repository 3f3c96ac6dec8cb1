"""The sampled part of a diagram's FMU model: its discrete blocks and its noise sources.

The instants are the ticks of :class:`~hrisim.core.solvers.grid.TickGrid` for the diagram's
settings with ``t_end`` the export horizon and ``step`` the FMU's ``cs_step``, taken on the
common divisor of the sample periods and offsets, ``t_end``, ``log_step`` and the step
(``step_on_grid``), so that an importer's steps of ``cs_step`` end on ticks: the instants
of hrisim's fixed-step runs at that step whenever it divides the others. Each discrete
block is one sample group (states ``block.z[1..n]``); each enabled table source
(``NoiseSource``) carries the rows hrisim draws for that horizon, from its own seeded
generator, so the FMU's noise is exactly the sequence of a run of the diagram up to
``t_end``; the same sequence goes on for :data:`PROBE_MARGIN` of the horizon past it (at
least one tick), where an importer's integrator may evaluate the model although its run
ends at ``t_end``.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca

from hrisim.core.solvers.grid import TickGrid
from hrisim.core.system import System

from .names import diagram_z_names
from .sampled import NoiseTable, SampledPart, SampleGroup

PROBE_MARGIN = 1 / 50  # fmpy's CVode takes steps of up to 1/50 of the experiment


def _table_text(block) -> str:
    values = ", ".join(f"{k} {block.p[k]}" for k in ("seed", "mean", "std") if k in block.p)
    return f"{block.type_name} {block.name}: {values}, drawn at export"


def sampled_part(diagram, system: System, horizon: float, cs_step: float):
    """The sampled part of the diagram's model, or None when it has no instants.

    Returns
    -------
    part : callable or None
        ``part(update)`` is the :class:`SampledPart` with the update function
        ``(t, x, z, u, p, e) -> z+``.
    e_full : casadi.SX
        ``e`` of the system (every table source's outputs) from the FMU's ``e`` symbol:
        zeros for disabled sources.
    e : casadi.SX
        The FMU's symbol ``e`` (the enabled tables' outputs).

    Raises
    ------
    ValueError
        If a table source has more than one output port.
    """
    enabled = [n for n in system.tables if n not in diagram.disabled]
    e = ca.SX.sym("e", sum(system.e.slots[(n, p)].size for n in enabled
                           for p in diagram.blocks[n].d.outputs))
    e_full = ca.SX.zeros(system.e.size)
    if not system.z.size and not enabled:
        return None, e_full, e
    settings = dataclasses.replace(diagram.settings, t_end=horizon, step=cs_step)
    grid = TickGrid(diagram.context(), settings, True, step_on_grid=True)
    ticks = grid.clock.ticks
    margin = max(1, math.ceil(grid.end_tick * PROBE_MARGIN))
    groups = []
    for name, slot in system.z.slots.items():
        sampling = diagram.blocks[name].sampling
        groups.append(SampleGroup(name, slot.start, slot.size, ticks(sampling.period),
                                  ticks(sampling.offset)))
    tables, start = [], 0
    for name in enabled:
        block = diagram.blocks[name]
        if len(block.d.outputs) != 1:
            raise ValueError(f"cannot export the diagram as an FMU: table source '{name}' "
                             f"({block.type_name}) has {len(block.d.outputs)} output ports; "
                             "one is supported")
        slot = system.e.slots[(name, next(iter(block.d.outputs)))]
        e_full[slot.slice] = e[start:start + slot.size]
        period, offset = ticks(block.sampling.period), ticks(block.sampling.offset)
        rows = block.table(grid.clock.hits(block.sampling.period, block.sampling.offset,
                                           grid.end_tick + margin).size)
        tables.append(NoiseTable(name, start, period, offset, rows, _table_text(block)))
        start += slot.size
    z_names = diagram_z_names(system)

    def part(update: ca.Function) -> SampledPart:
        return SampledPart(grid.clock.base, z_names, diagram.context().z0(),
                           update if z_names else None,
                           tuple(groups), e.numel(), tuple(tables),
                           grid.end_tick if tables else None, margin if tables else 0)

    return part, e_full, e
