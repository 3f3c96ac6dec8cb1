"""Variable-step integration with scipy's ``solve_ivp`` between consecutive instants; opaque
blocks are evaluated at every right-hand side, state events are located by the integrator."""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from .base import SegmentedSolver
from .culprit import culprit
from .events import Event


class ScipySolver(SegmentedSolver):
    """``method`` scipy: ``solve_ivp`` with ``settings.scipy_method``, rtol and atol."""

    def __init__(self, ctx, method: str):
        super().__init__(ctx, method)
        from scipy.integrate import solve_ivp  # here: scipy is slow to import

        self.solve_ivp = solve_ivp

    def segment(self, t0, t1, x, z, e, t_eval, recorded):
        """See :meth:`SegmentedSolver.segment`; fires the pending events on the way."""
        ctx = self.ctx
        first_bad = []

        def rhs(t, xv):
            ev = ctx.opaque_e(t, xv, z, e.copy()) if ctx.sys.opaque else e
            xdot = ctx.f_xdot(t, xv, z, ctx.p, ev)
            if not np.all(np.isfinite(xdot)) and (not first_bad or t < first_bad[0][0]):
                first_bad[:] = [(t, np.array(xv), ev)]
            return xdot

        while True:
            funcs = [self._event_function(ev, z, e) for ev in ctx.events]
            sol = self.solve_ivp(rhs, (t0, t1), x, method=ctx.s.scipy_method, rtol=ctx.s.rtol,
                            atol=ctx.s.atol, dense_output=True, events=funcs or None)
            if sol.status == -1:
                t_bad, x_bad = sol.t[-1], sol.y[:, -1]
                ev = ctx.opaque_e(t_bad, x_bad, z, e.copy()) if ctx.sys.opaque else e
                if first_bad:  # the earliest evaluation that produced NaN/Inf
                    t_bad, x_bad, ev = first_bad[0]
                raise SimulationError(f"{culprit(ctx, t_bad, x_bad, z, ev)}; the integrator "
                                      f"stopped: {sol.message}")
            t_end = sol.t[-1]
            inside = t_eval[t_eval < t_end]
            if inside.size:
                states = sol.sol(inside)
                if ctx.sys.opaque:
                    for k, t in enumerate(inside):
                        recorded.append(ctx.sample(t, states[:, k], z,
                                                   ctx.opaque_e(t, states[:, k], z, e.copy())))
                else:
                    recorded.append(ctx.samples(inside, states, z, e))
            t_eval = t_eval[t_eval >= t_end]
            x = sol.y[:, -1]
            if sol.status != 1:
                return x, t1, False
            k = next(i for i, te in enumerate(sol.t_events) if len(te))
            if ctx.fire(k, t_end).stop:
                return x, float(t_end), True
            t0 = t_end

    def _event_function(self, event: Event, z, e):
        def g(t, xv):
            return event.value(self.ctx, t, xv, z, e)

        g.terminal = True
        g.direction = event.direction
        return g
