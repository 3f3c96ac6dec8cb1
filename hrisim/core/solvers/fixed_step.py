"""Fixed-step RK4 or Euler in a Python loop: opaque blocks are held over each step (or
re-evaluated at every stage when they have continuous states), state events are located by
bisection on the step length."""

from __future__ import annotations

import numpy as np

from .base import Solver
from .steps import numeric_step, split_step, steps_per_tick
from .trace import Trace

BISECTIONS = 60  # halvings of the step that hold a crossing: to the last bit of a double


class FixedStepSolver(Solver):
    """``method`` rk4 or euler: ``steps_per_tick`` equal steps per tick of the grid."""

    fixed_step = True

    def run(self) -> Trace:
        ctx, grid = self.ctx, self.ctx.grid
        step = numeric_step(ctx, self.method == "euler")
        x, z, e = ctx.initial()
        n_sub = steps_per_tick(ctx)
        h = float(grid.clock.base) / n_sub
        log = set(grid.log_ticks.tolist())
        hits = set(grid.boundaries.tolist())
        recorded = [ctx.sample(0.0, x, z, e)]
        times = grid.clock.time(np.arange(grid.end_tick + 1)).tolist()
        with ctx.bar(grid.end_tick) as bar:
            for tick in range(grid.end_tick):
                t = times[tick]
                for j in range(n_sub):
                    x_prev, t_prev = x, t + j * h
                    t_next = times[tick + 1] if j == n_sub - 1 else t_prev + h
                    x = self._step(step, t_prev, x, z, e, h, t_next)
                    if ctx.sys.opaque and not (j == n_sub - 1 and tick + 1 in hits):
                        e = ctx.opaque_e(t_prev + h, x, z, e)  # (an instant does it itself)
                    fired = self._locate_event(step, t_prev, h, x_prev, x, z, e) \
                        if ctx.events else None
                    if fired is not None:
                        t_hit, x_hit, stop = fired
                        if stop:
                            recorded.append(ctx.sample(t_hit, x_hit, z, e))
                            return ctx.trace(recorded, self.method)
                        rest = t_prev + h - t_hit  # finish the step with the new parameters
                        x = step(t_hit, x_hit, z, ctx.p, e, rest)
                ctx.check(times[tick + 1], x, z, e)
                if tick + 1 in hits:
                    z, e = ctx.instant(tick + 1, x, z, e)
                if tick + 1 in log:
                    recorded.append(ctx.sample(times[tick + 1], x, z, e))
                bar.update(1)
        return ctx.trace(recorded, self.method)

    def _step(self, step, t, x, z, e, h, t_next):
        """One step of ``h`` from ``t`` to ``t_next`` (the grid's time, ``t + h`` up to
        rounding), split at the opaque blocks' time events up to ``t_next``, which are
        handled there; then the accepted step is passed on to the blocks that ask."""
        ctx, opaque = self.ctx, self.ctx.opaque_events
        start = t
        while (t_event := opaque.next_time(t, t_next)) is not None:
            x = split_step(ctx, step, t, x, z, e, t_event - t)
            x = opaque.handle(opaque.due_at(t_event), "time event", t_event, x, z, e)
            t = t_event
        if t < t_next:
            x = split_step(ctx, step, t, x, z, e, h if t == start else t_next - t)
        asking = opaque.completed(t_next, x, z, e) if opaque.watch else []
        return opaque.handle(asking, "step event", t_next, x, z, e) if asking else x

    def _locate_event(self, step, t0, h, x0, x1, z, e):
        """The first pending event that crosses inside one step, by bisection on the step
        length: ``(t, x, stop)`` where it fires, or None."""
        ctx = self.ctx
        for k, event in enumerate(ctx.events):
            g0 = event.value(ctx, t0, x0, z, e)
            g1 = event.value(ctx, t0 + h, x1, z, e)
            crossed = (g0 < 0 <= g1 and event.direction >= 0) or \
                      (g0 > 0 >= g1 and event.direction <= 0)
            if not crossed:
                continue
            lo, hi = 0.0, h
            for _ in range(BISECTIONS):
                mid = (lo + hi) / 2
                gm = event.value(ctx, t0 + mid, step(t0, x0, z, ctx.p, e, mid), z, e)
                if (gm >= 0) == (g1 >= 0):
                    hi = mid
                else:
                    lo = mid
            x_hit = step(t0, x0, z, ctx.p, e, hi)
            return t0 + hi, x_hit, ctx.fire(k, t0 + hi).stop
        return None
