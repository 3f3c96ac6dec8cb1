"""The tick grid of one run: sample, log and boundary instants, and the table sources' rows.

Every instant is an integer tick of one :class:`~hrisim.core.clock.Clock`; continuous
integration runs between consecutive ``boundaries`` (sample instants and timed events).
"""

from __future__ import annotations

import functools
import os

import numpy as np

from ..clock import Clock
from ..context import Context
from ..errors import DiagramError, Problem
from ..settings import SolverSettings
from ..system import System


class TickGrid:
    """Where the instants of a run fall.

    With ``fixed_step`` the grid's tick is one step: the largest that is at most
    ``settings.step`` and divides every instant (:meth:`Clock.stepped`), or with
    ``step_on_grid`` the common divisor of the instants and the step (an FMU's importer
    steps by multiples of the step); a timed event off it is listed in ``split_events``
    (the step it falls in is split there) instead of refining the grid.
    """

    def __init__(self, context: Context, settings: SolverSettings, fixed_step: bool,
                 step_on_grid: bool = False):
        system = context.system
        self.sys = system
        self.outputs = {n: list(context.blocks[n].d.outputs) for n in system.tables}
        s = settings
        sampled = {n: b.sampling for n, b in context.blocks.items() if b.sampling}
        times = [s.t_end, s.log_step]
        for sampling in sampled.values():
            times += [sampling.period, sampling.offset]
        events = sorted({t for n, b in context.blocks.items() if n not in context.disabled
                         for t in b.time_events() if 0 < t < s.t_end})
        if fixed_step:
            self.clock = Clock([*times, s.step]) if step_on_grid else \
                Clock(times).stepped(s.step)
            self.split_events = [t for t in events if not self.clock.on_grid(t)]
            events = [t for t in events if self.clock.on_grid(t)]
        else:
            self.clock = Clock(times + events)
            self.split_events = []
        self.end_tick = self.clock.ticks(s.t_end)
        refuse_too_large(system, s, self.clock, self.end_tick, sampled, fixed_step)
        self.log_ticks = self.clock.hits(s.log_step, 0.0, self.end_tick)
        if not self.log_ticks.size or self.log_ticks[-1] != self.end_tick:
            self.log_ticks = np.append(self.log_ticks, self.end_tick)  # the final instant
        self.hit_ticks = {n: self.clock.hits(sm.period, sm.offset, self.end_tick)
                          for n, sm in sampled.items()}
        self._event_ticks = [self.clock.ticks(t) for t in events]
        self.tables = {n: context.blocks[n].table(len(self.hit_ticks[n])) for n in system.tables}

    # Indexed on first use: a run compiled whole (casadi-rk4) steps through the instants
    # inside CasADi and never asks, and indexing every instant of a long run costs more
    # than a short run's integration.
    @functools.cached_property
    def due_at(self) -> dict[int, list[str]]:
        """tick -> the blocks that sample then."""
        due: dict[int, list[str]] = {}
        for name, ticks in self.hit_ticks.items():
            for tick in ticks.tolist():
                due.setdefault(tick, []).append(name)
        return due

    @functools.cached_property
    def boundaries(self) -> np.ndarray:
        """The sample instants and timed events, with 0 and the end: where continuous
        integration stops."""
        boundaries = {0, self.end_tick, *self._event_ticks}
        for ticks in self.hit_ticks.values():
            boundaries.update(ticks.tolist())
        return np.array(sorted(boundaries), dtype=np.int64)

    def due(self, tick: int) -> list[str]:
        """The blocks that sample at ``tick`` (the first instant without indexing them all)."""
        if tick == 0 and "due_at" not in self.__dict__:
            return [n for n, ticks in self.hit_ticks.items() if ticks.size and ticks[0] == 0]
        return self.due_at.get(tick, [])

    def table_e(self, tick: int, e: np.ndarray) -> np.ndarray:
        """``e`` with the table sources' outputs held from their last sample up to ``tick``."""
        for name, ticks in self.hit_ticks.items():
            if name in self.tables:
                row = max(int(np.searchsorted(ticks, tick, side="right")) - 1, 0)
                for port in self.outputs[name]:
                    e[self.sys.e.slots[(name, port)].slice] = self.tables[name][row]
        return e

    def table_sequence(self, ticks: np.ndarray, e0: np.ndarray) -> np.ndarray:
        """``e`` at each of ``ticks`` (one column each): ``e0`` with the tables' rows."""
        seq = np.repeat(e0[:, None], len(ticks), axis=1)
        for name, table in self.tables.items():
            rows = np.clip(np.searchsorted(self.hit_ticks[name], ticks, side="right") - 1, 0,
                           None)
            for port in self.outputs[name]:
                seq[self.sys.e.slots[(name, port)].slice, :] = table[rows].T
        return seq

    def mask_sequence(self, ticks: np.ndarray) -> np.ndarray:
        """1 where a discrete state's block samples at a tick (one column per tick), else 0."""
        mask = np.zeros((self.sys.z.size, len(ticks)))
        for name, slot in self.sys.z.slots.items():
            if name in self.hit_ticks:
                mask[slot.slice, :] = np.isin(ticks, self.hit_ticks[name])
        return mask


def available_memory() -> int:
    """Bytes of memory this process can still get (MemAvailable, within RLIMIT_AS)."""
    import resource

    try:
        with open("/proc/meminfo") as info:
            fields = dict(line.split(":", 1) for line in info)
        free = int(fields["MemAvailable"].split()[0]) * 1024
    except (OSError, KeyError, ValueError):
        free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    return free if limit == resource.RLIM_INFINITY else min(free, limit)


def refuse_too_large(system: System, settings: SolverSettings, clock: Clock, end_tick: int,
                     sampled: dict, fixed_step: bool) -> None:
    """Refuse a run whose grid and log would not fit in memory, before allocating them.

    Estimate: every log sample keeps t, x, z, e, p and the outputs (twice while the trace is
    assembled); every sample instant costs about 100 bytes of schedule; a fixed-step run keeps
    a few vectors per tick.
    """
    n_log = end_tick // max(clock.ticks(settings.log_step), 1) + 2
    width = 1 + system.x.size + system.z.size + system.e.size + system.p.size + system.y.size
    n_hits = sum(max(end_tick - clock.ticks(sm.offset), 0) // clock.ticks(sm.period) + 1
                 for sm in sampled.values())
    per_tick = 8 * (4 + 2 * (system.x.size + system.z.size + system.e.size)) if fixed_step \
        else 0
    need = 16 * width * n_log + 100 * n_hits + per_tick * end_tick
    have = available_memory()
    if need > have // 2:
        gib = 2.0**30
        raise DiagramError([Problem(
            "<solver>", None, "solver.t_end",
            f"the run would need about {need / gib:.3g} GiB of memory ({n_log:.3g} log "
            f"samples of {width} values, {end_tick:.3g} ticks of {float(clock.base):g} s, "
            f"{n_hits:.3g} sample instants), more than half of the {have / gib:.3g} GiB "
            "available", "shorten t_end, or log less often (a larger log_step)")])
