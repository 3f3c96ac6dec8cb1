"""Running a compiled diagram: which solver runs it, and what it must not be asked to do.

Semantics (shared by every solver, see :mod:`hrisim.core.solvers.context`): at a sample
instant every discrete block due then updates at once from the values just before the
instant; outputs are logged after the update (right-continuous). Continuous integration stops
exactly at every instant and timed event.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .context import Context
from .errors import DiagramError, Problem, SimulationError
from .settings import SolverSettings
from .solvers import SOLVERS
from .solvers.context import RunContext
from .solvers.events import Event
from .solvers.fixed_step import FixedStepSolver
from .solvers.grid import TickGrid
from .solvers.modes import step_note
from .solvers.steps import steps_per_tick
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


def refuse_bad_settings(settings: SolverSettings) -> None:
    """Times and tolerances must be finite positive numbers (NaN passes a ``> 0`` check
    nowhere, so say it here)."""
    bad = [Problem("<solver>", None, f"solver.{key}", f"{key} is {value}",
                   "give a finite positive number")
           for key in ("t_end", "step", "log_step", "rtol", "atol")
           if not (math.isfinite(value := getattr(settings, key)) and value > 0)]
    if bad:
        raise DiagramError(bad)


class Run:
    """One run of a compiled system with the values of ``context``."""

    def __init__(self, context: Context, settings: SolverSettings,
                 events: list[Event] | None = None, progress: bool | None = None,
                 log_keys: list[tuple[str, str]] | None = None, label: str = "simulating"):
        system = context.system
        self.sys = system
        refuse_bad_settings(settings)
        self.method = choose_method(system, settings, events or [])
        # Nothing to integrate: step through the instants.
        self.solver = SOLVERS[self.method] if system.x.size else FixedStepSolver
        grid = TickGrid(context, settings, SOLVERS[self.method].fixed_step or not system.x.size)
        self.ctx = RunContext(context, settings, events or [], grid, progress, log_keys, label)

    def run(self) -> Trace:
        blocks = self.ctx.blocks
        for name in self.sys.opaque:
            blocks[name].start(0.0, self.ctx.s.t_end)
        try:
            self._refuse_unsupported()
            self._refuse_non_finite()
            trace = self.solver(self.ctx, self.method).run()
        except SimulationError as exc:
            note = self._step_note()
            if not note:
                raise
            raise SimulationError(f"{exc}{note}") from exc
        finally:
            for name in self.sys.opaque:
                blocks[name].stop()
        end = trace.time[-1] if trace.time.size else 0.0
        for event in self.ctx.events:  # still pending
            trace.warnings.append(f"event '{event.name}' never fired (the run ended at "
                                  f"t = {end:g} s)")
        for text in trace.warnings:
            warnings.warn(text, stacklevel=3)
        return trace

    def _step_note(self) -> str:
        """Why a failed fixed-step run failed when its step is to blame (a mode that decays
        at t = 0 but that the step amplifies); else the empty string."""
        ctx = self.ctx
        if not (self.solver.fixed_step and self.sys.x.size and ctx.start is not None):
            return ""
        h = float(ctx.grid.clock.base) / steps_per_tick(ctx)
        return step_note(ctx, self.method, h, 0.0, *ctx.start)

    def _refuse_non_finite(self) -> None:
        """A NaN or infinite parameter or initial state ends the run before it starts (an
        infinite one is kept where its parameter allows it: a saturation's open limit)."""
        sys_, p, blocks = self.sys, self.ctx.p, self.ctx.blocks

        def open_ended(name: str, key: str) -> bool:
            spec = blocks[name].params.get(key)
            return spec is not None and spec.infinite

        values = [(name, f"parameter {key}", p[slot.slice], open_ended(name, key))
                  for (name, key), slot in sys_.p.slots.items()]
        values += [(name, "initial state x0", blocks[name].d.x0, False)
                   for name in sys_.x.slots]
        values += [(name, "initial state z0", blocks[name].d.z0, False)
                   for name in sys_.z.slots]
        for name, what, value, inf_allowed in values:
            bad = np.isnan(value) if inf_allowed else ~np.isfinite(value)
            if np.any(bad):
                raise SimulationError(f"at t = 0 s the {what} of "
                                      f"{blocks[name].type_name} '{name}' is "
                                      f"{np.asarray(value).tolist()}: give finite numbers")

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
        x, z = ctx.context.x0(), ctx.context.z0()
        e = np.zeros(sys_.e.size)
        for name in sys_.opaque:
            ctx.blocks[name].start(0.0, ctx.s.t_end)
        try:
            return ctx.y(0.0, x, z, ctx.opaque_e(0.0, x, z, e))
        finally:
            for name in sys_.opaque:
                ctx.blocks[name].stop()
