"""Variable-step integration with scipy's ``solve_ivp`` between consecutive instants; opaque
blocks are evaluated at every right-hand side, state events are located by the integrator."""

from __future__ import annotations

import numpy as np

from ..errors import SimulationError
from .base import SegmentedSolver
from .culprit import culprit
from .events import Event

# Bounds on the derivatives of one segment (the shipped 10 s scenarios need at most 2e4):
MAX_EVALUATIONS = 2 * 10**6
PROJECTED = 10**8  # past FIRST_LOOK, the pace so far may not project more than this
FIRST_LOOK = 10**5
MAX_BAD = 1000  # evaluations giving NaN/Inf while the step shrinks towards the first one


class _Abort(Exception):
    """Raised from the right-hand side to end ``solve_ivp`` at (t, x, e)."""

    def __init__(self, t, x, e, evaluations: int | None = None):
        super().__init__()
        self.t, self.x, self.e, self.evaluations = t, np.array(x), e, evaluations


class ScipySolver(SegmentedSolver):
    """``method`` scipy: ``solve_ivp`` with ``settings.scipy_method``, rtol and atol."""

    def __init__(self, ctx, method: str):
        super().__init__(ctx, method)
        from scipy.integrate import solve_ivp  # here: scipy is slow to import

        self.solve_ivp = solve_ivp

    def segment(self, t0, t1, x, z, e, t_eval, recorded):
        """See :meth:`SegmentedSolver.segment`; fires the pending events on the way.

        A non-finite time, state or derivative ends it at once (scipy would shrink a NaN
        step forever), and so does a pace that would need more than ``PROJECTED``
        derivatives to reach ``t1`` (steps collapsing on a diverging or very stiff system).
        """
        ctx = self.ctx
        evaluations, bad = 0, []  # bad: the earliest evaluation that gave NaN/Inf
        last = [t0, x, e]

        def rhs(t, xv):
            nonlocal evaluations
            evaluations += 1
            ev = ctx.opaque_e(t, xv, z, e.copy()) if ctx.sys.opaque else e
            last[:] = t, xv, ev
            xdot = ctx.f_xdot(t, xv, z, ctx.p, ev)
            if not np.isfinite(np.sum(xdot)):
                # scipy shrinks the step and retries, closing in on where it went bad ...
                if not bad or t < bad[0].t:
                    bad[:] = [_Abort(t, xv, ev)]
                # ... unless the step itself is no longer finite: then it would loop forever.
                if len(bad) > MAX_BAD or not np.isfinite(t):
                    raise bad[0]
                bad.append(None)
            if evaluations > FIRST_LOOK and (evaluations > MAX_EVALUATIONS or
                                             evaluations * (t1 - t0) > PROJECTED * (t - t0)):
                raise _Abort(t, xv, ev, evaluations)
            return xdot

        while True:
            funcs = [self._event_function(ev, z, e) for ev in ctx.events]
            try:
                # Only the log times and the end are kept: memory does not grow with steps.
                sol = self.solve_ivp(rhs, (t0, t1), x, method=ctx.s.scipy_method,
                                     rtol=ctx.s.rtol, atol=ctx.s.atol,
                                     t_eval=np.append(t_eval, t1), events=funcs or None)
            except _Abort as stop:
                found = culprit(ctx, stop.t, stop.x, z, stop.e)
                if stop.evaluations is None:
                    raise SimulationError(f"{found}; the integrator stopped") from None
                raise SimulationError(
                    f"{found}; the {ctx.s.scipy_method} integrator stopped after "
                    f"{stop.evaluations} derivatives on the way from {t0:.6g} s to {t1:.6g} s "
                    "(its steps collapsed); if the system is stiff rather than diverging, use "
                    "scipy_method BDF or Radau, or method cvodes") from None
            if sol.status == -1:
                t_bad, x_bad, e_bad = (bad[0].t, bad[0].x, bad[0].e) if bad else last
                raise SimulationError(f"{culprit(ctx, t_bad, x_bad, z, e_bad)}; the integrator "
                                      f"stopped: {sol.message}")
            if sol.status == 1:  # a terminal event: where it fired
                k = next(i for i, te in enumerate(sol.t_events) if len(te))
                t_end, x = float(sol.t_events[k][-1]), sol.y_events[k][-1]
            else:
                t_end, x = t1, sol.y[:, -1]
            inside = sol.t < t_end
            if np.any(inside):
                times, states = sol.t[inside], sol.y[:, inside]
                if ctx.sys.opaque:
                    for j, t in enumerate(times):
                        recorded.append(ctx.sample(t, states[:, j], z,
                                                   ctx.opaque_e(t, states[:, j], z, e.copy())))
                else:
                    recorded.append(ctx.samples(times, states, z, e))
            t_eval = t_eval[t_eval >= t_end]
            if sol.status != 1:
                return x, t1, False
            if ctx.fire(k, t_end).stop:
                return x, t_end, True
            t0 = t_end

    def _event_function(self, event: Event, z, e):
        def g(t, xv):
            return event.value(self.ctx, t, xv, z, e)

        g.terminal = True
        g.direction = event.direction
        return g
