"""The interface every solver family implements."""

from __future__ import annotations

from .context import RunContext
from .trace import Trace


class Solver:
    """Integrates one run between its instants and returns what it logged.

    A solver gets the shared :class:`RunContext` (grid, instants, opaque blocks, events, the
    record) and implements :meth:`run`. ``compiled`` solvers run the whole diagram inside
    CasADi: no block evaluated in Python and no state events. ``fixed_step`` solvers step on
    the tick grid, so its tick is one step (at most the step asked for).
    """

    compiled = False
    fixed_step = False

    def __init__(self, ctx: RunContext, method: str):
        self.ctx = ctx
        self.method = method  # the name the trace reports

    def run(self) -> Trace:
        raise NotImplementedError


class SegmentedSolver(Solver):
    """A variable-step solver: integrates each stretch between consecutive boundaries of the
    grid (sample instants, timed events) with z and e held, applying the instant at each
    boundary; implements :meth:`segment`."""

    def run(self) -> Trace:
        ctx, grid = self.ctx, self.ctx.grid
        x, z, e = ctx.initial()
        recorded = []
        log = set(grid.log_ticks.tolist())
        log_times = grid.clock.time(grid.log_ticks)
        bounds = grid.boundaries
        with ctx.bar(len(bounds) - 1) as bar:
            for i, tick in enumerate(bounds):
                t = grid.clock.time(int(tick))
                if i:
                    z, e = ctx.instant(int(tick), x, z, e)
                if int(tick) in log:
                    recorded.append(ctx.sample(t, x, z, e))
                if i == len(bounds) - 1:
                    break
                t_next = grid.clock.time(int(bounds[i + 1]))
                inside = log_times[(log_times > t) & (log_times < t_next)]
                x, t_stop, stopped = self.segment(t, t_next, x, z, e, inside, recorded)
                ctx.check(t_stop, x, z, e)
                if stopped:
                    recorded.append(ctx.sample(t_stop, x, z, e))
                    break
                bar.update(1)
        return ctx.trace(recorded, self.method)

    def segment(self, t0: float, t1: float, x, z, e, t_eval, recorded: list):
        """Integrate from ``t0`` to ``t1`` with z and e held, appending the samples at
        ``t_eval`` (strictly inside) to ``recorded``.

        Returns ``(x, t, stopped)``: the state where it ended, and whether an event stopped
        the run there. Raises :class:`SimulationError` naming the block when it fails.
        """
        raise NotImplementedError
