"""Running a compiled diagram: which solver runs it, and what it must not be asked to do.

Semantics (shared by every solver, see :mod:`hrisim.core.solvers.context`): at a sample
instant every discrete block due then updates at once from the values just before the
instant; outputs are logged after the update (right-continuous). Continuous integration stops
exactly at every instant and timed event.
"""

from __future__ import annotations

import numpy as np

from .errors import DiagramError, Problem
from .settings import SolverSettings
from .solvers import SOLVERS
from .solvers.context import RunContext
from .solvers.events import Event
from .solvers.fixed_step import FixedStepSolver
from .solvers.grid import TickGrid
from .solvers.trace import Trace
from .system import System

__all__ = ["Event", "Run", "Trace", "choose_method"]


def choose_method(system: System, settings: SolverSettings, events: list[Event]) -> str:
    """The method a run uses: the settings' own, or for ``auto`` the fastest accurate one."""
    if settings.method != "auto":
        return settings.method
    if system.opaque or events:
        return "scipy"
    if not system.z.size and not system.tables:
        return "cvodes"
    return "casadi-rk4"


class Run:
    """One run of a :class:`System` from its initial state with parameters ``p``."""

    def __init__(self, system: System, settings: SolverSettings, p: np.ndarray,
                 events: list[Event] | None = None, progress: bool | None = None,
                 log_keys: list[tuple[str, str]] | None = None):
        self.sys = system
        self.method = choose_method(system, settings, events or [])
        # Nothing to integrate: step through the instants.
        self.solver = SOLVERS[self.method] if system.x.size else FixedStepSolver
        grid = TickGrid(system, settings, SOLVERS[self.method].fixed_step or not system.x.size)
        self.ctx = RunContext(system, settings, p, events or [], grid, progress, log_keys)

    def run(self) -> Trace:
        sys_ = self.sys
        for name in sys_.opaque:
            sys_.blocks[name].start(0.0)
        try:
            self._refuse_unsupported()
            return self.solver(self.ctx, self.method).run()
        finally:
            for name in sys_.opaque:
                sys_.blocks[name].stop()

    def _refuse_unsupported(self) -> None:
        """A compiled method cannot locate state events or evaluate blocks in Python."""
        method, sys_ = self.method, self.sys
        own = self.ctx.opaque_events
        if own.n_indicators and self.solver.fixed_step:
            raise DiagramError([Problem(
                "<solver>", None, "solver.method",
                f"{method} does not locate the event indicators of "
                f"{', '.join(own.with_indicators)}", "use method scipy (auto picks it)")])
        if not SOLVERS[method].compiled:
            return
        if self.ctx.events:
            raise DiagramError([Problem("<solver>", None, "solver.method",
                                        f"{method} cannot locate state events",
                                        "use method scipy, rk4 or euler")])
        if sys_.x.size and sys_.opaque:
            raise DiagramError([Problem(
                "<solver>", None, "solver.method",
                f"{method} runs the whole diagram inside CasADi, but "
                f"{', '.join(sys_.opaque)} is evaluated in Python",
                "use method scipy, rk4 or euler (auto picks scipy)")])

    def initial_outputs(self) -> np.ndarray:
        """Every output at t = 0 from the initial state, before any sample instant, with
        table sources (noise) at zero: where the system starts, not its first measurement."""
        sys_, ctx = self.sys, self.ctx
        x, z = sys_.x0(), sys_.z0()
        e = np.zeros(sys_.e.size)
        for name in sys_.opaque:
            sys_.blocks[name].start(0.0)
        try:
            return ctx.y(0.0, x, z, ctx.opaque_e(0.0, x, z, e))
        finally:
            for name in sys_.opaque:
                sys_.blocks[name].stop()
