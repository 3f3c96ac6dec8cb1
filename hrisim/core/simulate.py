"""Running a compiled diagram: variable-step and fixed-step, multi-rate, with state events.

Semantics: at a sample instant every discrete block due then updates at once from the values
just before the instant, table sources move to their next sample and co-simulated FMUs
exchange and step as the co-simulation master rules (`hrisim.fmus.master`); outputs are
logged after the update (right-continuous). Continuous integration stops exactly at every
instant and timed event. A run's state lives here, never in the blocks.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hrisim.fmus.master import CoSimulationMaster

from .block import OpaqueBlock
from .clock import Clock
from .errors import DiagramError, Problem, SimulationError
from .fastcall import FastFunction
from .settings import SolverSettings
from .system import System


@dataclass
class Event:
    """A state event: ``signal`` (flat index ``index`` into y) crossing ``level``."""

    name: str
    index: int
    level: float
    direction: int  # +1 rising, -1 falling, 0 either
    stop: bool
    sets: list = field(default_factory=list)  # (p-vector slice, value) pairs


@dataclass
class Trace:
    """What a run produced: log times, every logged output row, and the events that fired."""

    time: np.ndarray
    y: np.ndarray
    events: list[tuple[str, float]]
    method: str
    columns: dict  # (block, port) -> columns of y


def progress_enabled() -> bool:
    return sys.stderr.isatty() and not os.environ.get("CI")


class Run:
    """One run of a :class:`System` from its initial state with parameters ``p``."""

    def __init__(self, system: System, settings: SolverSettings, p: np.ndarray,
                 events: list[Event] | None = None, progress: bool | None = None,
                 log_keys: list[tuple[str, str]] | None = None):
        self.sys = system
        self.s = settings
        self.p = np.array(p, dtype=float)
        self.events = events or []
        self.progress = progress_enabled() if progress is None else progress
        self.log_keys = log_keys  # the outputs to record (None: all)
        self.fired: list[tuple[str, float]] = []
        self._setup_clock()
        args = list(system.symbols)
        self.f_y = system.cached("y", lambda: ca.Function("y", args, [system.Y]))
        self.y_at = system.cached("y fast", lambda: FastFunction(self.f_y))
        self.f_xdot = system.cached("xdot fast", lambda: FastFunction(
            ca.Function("xdot", args, [system.XDOT])))
        self.f_znext = system.cached("znext fast", lambda: FastFunction(
            ca.Function("znext", args, [system.ZNEXT])))
        self.opaque_inputs = system.cached("opaque inputs", lambda: {
            name: FastFunction(f) for name, f in system.opaque_inputs.items()})
        # Opaque blocks with continuous states (an FMU in Model Exchange) get their part of x.
        self.stateful = [n for n in system.opaque if system.blocks[n].d.x0.size]
        self.master = CoSimulationMaster(system, settings.master)
        self.feeds_through = {n: n not in self.master and any(
            system.blocks[n].feeds(o) for o in system.blocks[n].d.outputs)
                              for n in system.opaque}  # CS FMUs hold between points

    # -- the tick grid ------------------------------------------------------------------------
    def _setup_clock(self) -> None:
        sys_, s = self.sys, self.s
        self.sampled = {n: b.sampling for n, b in sys_.blocks.items() if b.sampling}
        times = [s.t_end, s.log_step]
        for sampling in self.sampled.values():
            times += [sampling.period, sampling.offset]
        events = sorted({t for n, b in sys_.blocks.items() if n not in sys_.disabled
                         for t in b.time_events() if 0 < t < s.t_end})
        if self.method in ("rk4", "euler", "casadi-rk4") or not sys_.x.size:
            # Fixed steps: a timed event off the step grid splits the step it falls in.
            self.clock = Clock([*times, s.step])
            self.split_events = [t for t in events if not self.clock.on_grid(t)]
            events = [t for t in events if self.clock.on_grid(t)]
        else:
            self.clock = Clock(times + events)
            self.split_events = []
        self.end_tick = self.clock.ticks(s.t_end)
        self.log_ticks = self.clock.hits(s.log_step, 0.0, self.end_tick)
        if not self.log_ticks.size or self.log_ticks[-1] != self.end_tick:
            self.log_ticks = np.append(self.log_ticks, self.end_tick)  # the final instant
        self.hit_ticks = {n: self.clock.hits(sm.period, sm.offset, self.end_tick)
                          for n, sm in self.sampled.items()}
        self.due_at: dict[int, list[str]] = {}  # tick -> the blocks that sample then
        for name, ticks in self.hit_ticks.items():
            for tick in ticks.tolist():
                self.due_at.setdefault(tick, []).append(name)
        boundaries = {0, self.end_tick, *(self.clock.ticks(t) for t in events)}
        for ticks in self.hit_ticks.values():
            boundaries.update(ticks.tolist())
        self.boundaries = np.array(sorted(boundaries), dtype=np.int64)
        self.tables = {n: sys_.blocks[n].table(len(self.hit_ticks[n])) for n in sys_.tables}

    @property
    def method(self) -> str:
        s, sys_ = self.s, self.sys
        if s.method != "auto":
            return s.method
        if sys_.opaque or self.events:
            return "scipy"
        if not sys_.z.size and not sys_.tables:
            return "cvodes"
        return "casadi-rk4"

    # -- state at instants ---------------------------------------------------------------------
    def _table_e(self, tick: int, e: np.ndarray) -> np.ndarray:
        for name, ticks in self.hit_ticks.items():
            if name in self.tables:
                row = max(int(np.searchsorted(ticks, tick, side="right")) - 1, 0)
                for port in self.sys.blocks[name].d.outputs:
                    e[self.sys.e.slots[(name, port)].slice] = self.tables[name][row]
        return e

    def _inputs(self, name: str, t: float, x, z, e) -> dict:
        """The inputs of opaque block ``name`` at (t, x, z, e), by port."""
        if not self.sys.blocks[name].d.inputs:
            return {}
        return self.sys.split_inputs(name, self.opaque_inputs[name](t, x, z, self.p, e))

    def _opaque_e(self, t: float, x, z, e: np.ndarray) -> np.ndarray:
        """Fill ``e`` with the opaque blocks' outputs (and state derivatives) at (t, x, z)."""
        for name in self.stateful:
            self.sys.blocks[name].set_state_numeric(t, x[self.sys.x.slots[name].slice])
        for name in self.sys.opaque:
            block: OpaqueBlock = self.sys.blocks[name]
            feeds = self.feeds_through[name]  # outputs without feedthrough need no inputs
            u = self._inputs(name, t, x, z, e) if feeds else {}
            for port, value in block.output_numeric(t, u).items():
                e[self.sys.e.slots[(name, port)].slice] = value
        for name in self.stateful:
            xdot = self.sys.blocks[name].derivative_numeric(t, self._inputs(name, t, x, z, e))
            e[self.sys.e.slots[(name, "__xdot__")].slice] = xdot
        return e

    def _instant(self, tick: int, x, z, e):
        """Apply the updates due at ``tick``; returns the new (z, e)."""
        t = self.clock.time(tick)
        due = self.due_at.get(tick, ())
        if self.sys.opaque:
            e = self._opaque_e(t, x, z, e.copy())  # the values just before the instant
        if not due:
            return z, e
        e = self.master.communicate(t, due, e, lambda name, ev: self._inputs(name, t, x, z, ev),
                                    lambda ev: self._opaque_e(t, x, z, ev))
        znext = self.f_znext(t, x, z, self.p, e) if z.size else z
        stepped = [(name, self._inputs(name, t, x, z, e)) for name in due
                   if isinstance(self.sys.blocks[name], OpaqueBlock)
                   and name not in self.sys.disabled and name not in self.master]
        z = z.copy()
        for name in due:
            if name in self.sys.z.slots:
                sl = self.sys.z.slots[name].slice
                z[sl] = znext[sl]
        for name, u in stepped:
            self.sys.blocks[name].update_numeric(t, u)
        e = self._table_e(tick, e.copy())
        return z, self._opaque_e(t, x, z, e)

    # -- entry point ---------------------------------------------------------------------------
    def run(self) -> Trace:
        sys_ = self.sys
        for name in sys_.opaque:
            sys_.blocks[name].start(0.0)
        try:
            method = self.method
            runner = {"scipy": self._run_scipy, "rk4": self._run_fixed, "euler": self._run_fixed,
                      "casadi-rk4": self._run_casadi_rk4, "cvodes": self._run_cvodes}[method]
            compiled = method in ("cvodes", "casadi-rk4")
            if self.events and compiled:
                raise DiagramError([Problem("<solver>", None, "solver.method",
                                            f"{method} cannot locate state events",
                                            "use method scipy, rk4 or euler")])
            if not sys_.x.size:
                runner = self._run_fixed  # nothing to integrate: step through the instants
            elif sys_.opaque and compiled:
                raise DiagramError([Problem(
                    "<solver>", None, "solver.method",
                    f"{method} runs the whole diagram inside CasADi, but "
                    f"{', '.join(sys_.opaque)} is evaluated in Python",
                    "use method scipy, rk4 or euler (auto picks scipy)")])
            return runner()
        finally:
            for name in sys_.opaque:
                sys_.blocks[name].stop()

    def initial_outputs(self) -> np.ndarray:
        """Every output at t = 0 from the initial state, before any sample instant, with
        table sources (noise) at zero: where the system starts, not its first measurement."""
        x, z = self.sys.x0(), self.sys.z0()
        e = np.zeros(self.sys.e.size)
        for name in self.sys.opaque:
            self.sys.blocks[name].start(0.0)
        try:
            return self._y(0.0, x, z, self._opaque_e(0.0, x, z, e))
        finally:
            for name in self.sys.opaque:
                self.sys.blocks[name].stop()

    def _initial(self):
        x, z = self.sys.x0(), self.sys.z0()
        e = self._table_e(0, np.zeros(self.sys.e.size))
        e = self._opaque_e(0.0, x, z, e)
        z, e = self._instant(0, x, z, e)
        return x, z, e

    def _y(self, t, x, z, e) -> np.ndarray:
        if self.stateful:
            e = self._opaque_e(t, x, z, e.copy())
        return self.y_at(t, x, z, self.p, e)

    def _check(self, t: float, x, z, e) -> None:
        """Stop the run when the state is no longer finite, naming the block at fault."""
        if not np.isfinite(np.sum(x)):  # a NaN or Inf anywhere makes the sum non-finite
            raise SimulationError(self._culprit(t, x, z, e))

    def _culprit(self, t: float, x, z, e, y=None) -> str:
        """Which block went bad at ``t``: the first non-finite output in execution order,
        else the first non-finite state derivative, else the fastest-growing state."""
        sys_ = self.sys
        with np.errstate(all="ignore"):
            y = self._y(t, x, z, e) if y is None else y
            for name, port in sys_.graph.order:
                if not np.all(np.isfinite(sys_.signal(y, name, port))):
                    return (f"at t = {t:.6g} s the output {name}.{port} of "
                            f"{sys_.blocks[name].type_name} '{name}' is not finite")
            xdot = self.f_xdot(t, np.nan_to_num(x), z, self.p, e)
        rates = {name: float(np.max(np.abs(xdot[slot.slice]), initial=0.0))
                 for name, slot in sys_.x.slots.items()}
        for name, rate in rates.items():
            if not np.isfinite(rate):
                return (f"at t = {t:.6g} s the state derivative of "
                        f"{sys_.blocks[name].type_name} '{name}' is not finite")
        if rates:
            name = max(rates, key=rates.get)
            ports = {port: float(np.max(np.abs(sys_.signal(y, name, port)), initial=0.0))
                     for port in sys_.blocks[name].d.outputs}
            shown = f"; its output {name}.{max(ports, key=ports.get)} reaches " \
                f"{max(ports.values()):.3g}" if ports else ""
            return (f"at t = {t:.6g} s the state of {sys_.blocks[name].type_name} '{name}' "
                    f"diverges (|dx/dt| = {rates[name]:.3g}{shown})")
        return f"at t = {t:.6g} s the state became NaN/Inf"

    def _bar(self, total: int):
        from tqdm import tqdm

        return tqdm(total=total, disable=not self.progress, unit="step", leave=False,
                    desc="simulating")

    def _trace(self, samples: list, method: str) -> Trace:
        """Evaluate the logged outputs at the recorded samples in one mapped call."""
        n = sum(block[0].shape[1] for block in samples)
        if not n:
            return Trace(np.zeros(0), np.zeros((0, 0)), self.fired, method, {})
        def widen(a, k):  # shared z, e, p (one column) repeated for the block's samples
            return a if a.shape[1] == k else np.repeat(a, k, axis=1)

        t, xs, zs, es, ps = (np.concatenate([widen(b[i], b[0].shape[1]) for b in samples],
                                            axis=1) for i in range(5))
        same_p = all(np.array_equal(b[4], samples[0][4]) for b in samples)
        f_log, columns = self._log_function()
        linear = self._linear_log(f_log, columns) if same_p else None
        if linear is not None:  # outputs linear in the state alone (q, qdot): y = A(p) x
            y = (linear(samples[0][4]).full() @ xs).T
        elif same_p:  # p enters once instead of once per sample
            mapped = self.sys.cached(("log map", tuple(columns), n),
                                     lambda: f_log.map("logged_map", "serial", n, [3], []))
            y = mapped(t, xs, zs, samples[0][4], es).full().T
        else:
            y = f_log.map(n)(t, xs, zs, ps, es).full().T
        if not np.all(np.isfinite(y)):
            k = int(np.argmax(~np.all(np.isfinite(y), axis=1)))
            self.p = ps[:, k]
            raise SimulationError(self._culprit(float(t[0, k]), xs[:, k], zs[:, k], es[:, k]))
        return Trace(t.reshape(-1), y.reshape(n, -1), self.fired, method, columns)

    def _log_function(self):
        """The logged outputs as one function (cached per selection), and their columns."""
        keys = self.log_keys if self.log_keys is not None else list(self.sys.y.slots)
        columns, start = {}, 0
        for key in keys:
            size = self.sys.y.slots[key].size
            columns[key] = slice(start, start + size)
            start += size

        def build():
            Y = self.sys.Y
            rows = [Y[self.sys.y.slots[key].slice] for key in keys]
            return ca.Function("logged", list(self.sys.symbols),
                               [ca.vertcat(*rows) if rows else ca.SX(0, 1)])

        return self.sys.cached(("log", tuple(keys)), build), columns

    def _linear_log(self, f_log: ca.Function, columns: dict):
        """``A(p)`` when the logged outputs are linear in x and depend on nothing else but p
        (logging states costs a matrix product then), else None."""
        def build():
            t, X, Z, P, E = self.sys.symbols
            y = f_log(t, X, Z, P, E)
            others = ca.vertcat(t, Z, E)
            if ca.depends_on(y, others) or not ca.is_linear(y, X) or \
                    ca.depends_on(ca.substitute(y, X, ca.DM.zeros(X.shape)), P):
                return None
            return ca.Function("logged_matrix", [P], [ca.densify(ca.jacobian(y, X))])

        return self.sys.cached(("log matrix", tuple(columns)), build)

    def _sample(self, t, x, z, e) -> tuple:
        """A copy of everything the outputs at ``t`` depend on (events may change p)."""
        return self._samples(np.atleast_1d(float(t)), np.array(x, dtype=float).reshape(-1, 1),
                             z, e)

    def _samples(self, times, states, z, e) -> tuple:
        """Samples at ``times`` (states one per column) sharing z, e and p."""
        return (np.asarray(times, dtype=float).reshape(1, -1), np.asarray(states, dtype=float),
                np.array(z, dtype=float).reshape(-1, 1), np.array(e, dtype=float).reshape(-1, 1),
                self.p.copy().reshape(-1, 1))

    # -- variable step with scipy --------------------------------------------------------------
    def _run_scipy(self) -> Trace:
        from scipy.integrate import solve_ivp

        x, z, e = self._initial()
        samples = []
        log = set(self.log_ticks.tolist())
        log_times = self.clock.time(self.log_ticks)
        bounds = self.boundaries
        stopped = False
        with self._bar(len(bounds) - 1) as bar:
            for i, tick in enumerate(bounds):
                t = self.clock.time(int(tick))
                if i:
                    z, e = self._instant(int(tick), x, z, e)
                if int(tick) in log:
                    samples.append(self._sample(t, x, z, e))
                if i == len(bounds) - 1 or stopped:
                    break
                t_next = self.clock.time(int(bounds[i + 1]))
                inside = log_times[(log_times > t) & (log_times < t_next)]
                x, t_stop, stopped = self._scipy_segment(solve_ivp, t, t_next, x, z, e, inside,
                                                         samples)
                self._check(t_stop, x, z, e)
                if stopped:
                    samples.append(self._sample(t_stop, x, z, e))
                    break
                bar.update(1)
        return self._trace(samples, "scipy")

    def _scipy_segment(self, solve_ivp, t0, t1, x, z, e, t_eval, samples):
        first_bad = []

        def rhs(t, xv):
            ev = self._opaque_e(t, xv, z, e.copy()) if self.sys.opaque else e
            xdot = self.f_xdot(t, xv, z, self.p, ev)
            if not np.all(np.isfinite(xdot)) and (not first_bad or t < first_bad[0][0]):
                first_bad[:] = [(t, np.array(xv), ev)]
            return xdot

        funcs = [self._event_function(ev, z, e) for ev in self.events]
        while True:
            sol = solve_ivp(rhs, (t0, t1), x, method=self.s.scipy_method, rtol=self.s.rtol,
                            atol=self.s.atol, dense_output=True, events=funcs or None)
            if sol.status == -1:
                t_bad, x_bad = sol.t[-1], sol.y[:, -1]
                ev = self._opaque_e(t_bad, x_bad, z, e.copy()) if self.sys.opaque else e
                if first_bad:  # the earliest evaluation that produced NaN/Inf
                    t_bad, x_bad, ev = first_bad[0]
                raise SimulationError(f"{self._culprit(t_bad, x_bad, z, ev)}; the integrator "
                                      f"stopped: {sol.message}")
            t_end = sol.t[-1]
            inside = t_eval[t_eval < t_end]
            if inside.size:
                states = sol.sol(inside)
                if self.sys.opaque:
                    for k, t in enumerate(inside):
                        samples.append(self._sample(t, states[:, k], z,
                                                    self._opaque_e(t, states[:, k], z, e.copy())))
                else:
                    samples.append(self._samples(inside, states, z, e))
            t_eval = t_eval[t_eval >= t_end]
            x = sol.y[:, -1]
            if sol.status != 1:
                return x, t1, False
            k = next(i for i, te in enumerate(sol.t_events) if len(te))
            event = self.events[k]
            self.fired.append((event.name, float(t_end)))
            if event.stop:
                return x, float(t_end), True
            for sl, value in event.sets:
                self.p[sl] = value
            t0 = t_end
            funcs = [f for i, f in enumerate(funcs) if i != k]
            self.events = [ev for i, ev in enumerate(self.events) if i != k]

    def _event_function(self, event: Event, z, e):
        def g(t, xv):
            return self._y(t, xv, z, e)[event.index] - event.level

        g.terminal = True
        g.direction = event.direction
        return g

    # -- fixed step in a Python loop (opaque blocks are held over each step) ---------------------
    def _numeric_step(self, euler: bool):
        """``step(t, x, z, p, e, h) -> x`` for the Python loop: the compiled step, or, with
        opaque continuous states, RK4 stages that re-evaluate those blocks at every stage."""
        if not self.stateful:
            return self.sys.cached(("step fast", euler),
                                   lambda: FastFunction(self._step_function(euler)))

        def step(t, x, z, p, e, h):
            def f(ts, xs):
                return self.f_xdot(ts, xs, z, p, self._opaque_e(ts, xs, z, np.array(e)))

            x = np.asarray(x, dtype=float).reshape(-1)
            if euler:
                return x + h * f(t, x)
            k1 = f(t, x)
            k2 = f(t + h / 2, x + h / 2 * k1)
            k3 = f(t + h / 2, x + h / 2 * k2)
            k4 = f(t + h * (1 - 1e-9), x + h * k3)  # as in the compiled step
            return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

        return step

    def _step_function(self, euler: bool) -> ca.Function:
        t, X, Z, P, E = self.sys.symbols
        h = ca.SX.sym("h")
        f = ca.Function("f", [t, X, Z, P, E], [self.sys.XDOT])
        if euler:
            x_next = X + h * f(t, X, Z, P, E)
        else:
            k1 = f(t, X, Z, P, E)
            k2 = f(t + h / 2, X + h / 2 * k1, Z, P, E)
            k3 = f(t + h / 2, X + h / 2 * k2, Z, P, E)
            # The last stage looks at the end of the step from inside it, so that a timed
            # event exactly at t + h (a step switching on) acts from the next step on.
            k4 = f(t + h * (1 - 1e-9), X + h * k3, Z, P, E)
            x_next = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("step", [t, X, Z, P, E, h], [x_next])

    def _steps_per_tick(self) -> int:
        return max(1, int(np.ceil(float(self.clock.base) / self.s.step - 1e-9)))

    def _run_fixed(self) -> Trace:
        step = self._numeric_step(self.method == "euler")
        x, z, e = self._initial()
        n_sub = self._steps_per_tick()
        h = float(self.clock.base) / n_sub
        log = set(self.log_ticks.tolist())
        hits = set(self.boundaries.tolist())
        samples = [self._sample(0.0, x, z, e)]
        times = self.clock.time(np.arange(self.end_tick + 1)).tolist()
        with self._bar(self.end_tick) as bar:
            for tick in range(self.end_tick):
                t = times[tick]
                for j in range(n_sub):
                    x_prev, t_prev = x, t + j * h
                    x = self._split_step(step, t_prev, x, z, e, h)
                    if self.sys.opaque and not (j == n_sub - 1 and tick + 1 in hits):
                        e = self._opaque_e(t_prev + h, x, z, e)  # (an instant does it itself)
                    fired = self._fixed_events(step, t_prev, h, x_prev, x, z, e) \
                        if self.events else None
                    if fired is not None:
                        t_hit, x_hit, stop = fired
                        if stop:
                            samples.append(self._sample(t_hit, x_hit, z, e))
                            return self._trace(samples, self.method)
                        rest = t_prev + h - t_hit  # finish the step with the new parameters
                        x = step(t_hit, x_hit, z, self.p, e, rest)
                self._check(times[tick + 1], x, z, e)
                if tick + 1 in hits:
                    z, e = self._instant(tick + 1, x, z, e)
                if tick + 1 in log:
                    samples.append(self._sample(times[tick + 1], x, z, e))
                bar.update(1)
        return self._trace(samples, self.method)

    def _split_step(self, step, t, x, z, e, h):
        """One fixed step, split at the timed events that fall inside it."""
        for t_event in self.split_events:
            if t < t_event < t + h:
                x = step(t, x, z, self.p, e, t_event - t)
                h, t = t + h - t_event, t_event
        return step(t, x, z, self.p, e, h)

    def _fixed_events(self, step, t0, h, x0, x1, z, e):
        """Locate a crossing inside one step by bisection on the step length."""
        for k, event in enumerate(self.events):
            g0 = self._y(t0, x0, z, e)[event.index] - event.level
            g1 = self._y(t0 + h, x1, z, e)[event.index] - event.level
            crossed = (g0 < 0 <= g1 and event.direction >= 0) or \
                      (g0 > 0 >= g1 and event.direction <= 0)
            if not crossed:
                continue
            lo, hi = 0.0, h
            for _ in range(60):
                mid = (lo + hi) / 2
                xm = step(t0, x0, z, self.p, e, mid)
                gm = self._y(t0 + mid, xm, z, e)[event.index] - event.level
                if (gm >= 0) == (g1 >= 0):
                    hi = mid
                else:
                    lo = mid
            x_hit = step(t0, x0, z, self.p, e, hi)
            self.fired.append((event.name, t0 + hi))
            del self.events[k]
            if not event.stop:
                for sl, value in event.sets:
                    self.p[sl] = value
            return t0 + hi, x_hit, event.stop
        return None

    # -- fixed step entirely inside CasADi ---------------------------------------------------------
    def _tick_function(self, n_sub: int, h: float) -> ca.Function:
        """One tick of ``n_sub`` RK4 steps followed by the discrete updates due at its end
        (cached on the shared system: building it is the costly part)."""
        return self.sys.cached(("tick", n_sub, h), lambda: self._build_tick(n_sub, h))

    def _build_tick(self, n_sub: int, h: float) -> ca.Function:
        sys_ = self.sys
        t, X, Z, P, E = sys_.symbols
        step = self._step_function(False)
        mask = ca.SX.sym("mask", sys_.z.size)
        xk = X
        for j in range(n_sub):
            xk = step(t + j * h, xk, Z, P, E, h)
        znext = ca.Function("zn", [t, X, Z, P, E], [sys_.ZNEXT])(t + n_sub * h, xk, Z, P, E)
        zk = ca.if_else(mask > 0.5, znext, Z) if sys_.z.size else Z
        return ca.Function("tick", [ca.vertcat(X, Z), t, P, E, mask], [ca.vertcat(xk, zk)],
                           {"cse": True})  # merge the subexpressions the blocks repeat

    CHUNK = 500  # ticks per mapaccum call: building one grows with the square of its length

    def _run_casadi_rk4(self) -> Trace:
        sys_ = self.sys
        n_sub = self._steps_per_tick()
        tick_fn = self._tick_function(n_sub, float(self.clock.base) / n_sub)
        n = self.end_tick
        x0, z0, e0 = self._initial()
        ticks = np.arange(n, dtype=np.int64)
        e_seq = self._table_sequence(ticks, e0)
        mask_seq = self._mask_sequence(ticks + 1)
        times_seq = self.clock.time(ticks)[None, :]
        runners = self.sys.cached(("runners", n_sub), dict)
        split = sorted({int(t // float(self.clock.base)) for t in self.split_events})
        xz, parts, start = np.concatenate([x0, z0]), [], 0
        with self._bar(n) as bar:
            while start < n and np.all(np.isfinite(xz)):
                if split and split[0] == start:  # a tick with a timed event inside it
                    out = self._split_tick(split.pop(0), n_sub, xz, e_seq, mask_seq)
                else:
                    m = min(self.CHUNK, n - start, (split[0] if split else n) - start)
                    if m not in runners:
                        runners[m] = tick_fn.mapaccum(f"run{m}", m)
                    block = slice(start, start + m)
                    out = runners[m](xz, times_seq[:, block], self.p, e_seq[:, block],
                                     mask_seq[:, block]).full()
                parts.append(out)
                xz = out[:, -1]
                start += out.shape[1]
                bar.update(out.shape[1])
        states = np.column_stack(parts) if parts else np.zeros((xz.size, 0))
        nx = sys_.x.size
        done = states.shape[1]
        all_x = np.column_stack([x0, states[:nx, :]])
        all_z = np.column_stack([z0, states[nx:, :]])
        e_all = np.column_stack([e0, self._table_sequence(ticks[:done] + 1, e0)])
        if not np.all(np.isfinite(all_x)):
            bad = int(np.argmax(~np.all(np.isfinite(all_x), axis=0)))
            self._check(self.clock.time(bad), all_x[:, bad], all_z[:, bad], e_all[:, bad])
        sel = self.log_ticks
        samples = [(self.clock.time(sel)[None, :], all_x[:, sel], all_z[:, sel], e_all[:, sel],
                    self.p.reshape(-1, 1))]
        return self._trace(samples, "casadi-rk4")

    def _split_tick(self, tick: int, n_sub: int, xz, e_seq, mask_seq) -> np.ndarray:
        """The tick holding an off-grid timed event, stepped in Python with the step split
        there, then the discrete updates due at its end (as the compiled tick does)."""
        step = self._numeric_step(False)
        nx = self.sys.x.size
        x, z, e = xz[:nx], xz[nx:], e_seq[:, tick]
        h = float(self.clock.base) / n_sub
        t = self.clock.time(tick)
        for j in range(n_sub):
            x = self._split_step(step, t + j * h, x, z, e, h)
        if z.size:
            znext = self.f_znext(self.clock.time(tick + 1), x, z, self.p, e)
            z = np.where(mask_seq[:, tick] > 0.5, znext, z)
        return np.concatenate([x, z])[:, None]

    def _table_sequence(self, ticks: np.ndarray, e0: np.ndarray) -> np.ndarray:
        seq = np.repeat(e0[:, None], len(ticks), axis=1)
        for name, table in self.tables.items():
            rows = np.clip(np.searchsorted(self.hit_ticks[name], ticks, side="right") - 1, 0,
                           None)
            for port in self.sys.blocks[name].d.outputs:
                seq[self.sys.e.slots[(name, port)].slice, :] = table[rows].T
        return seq

    def _mask_sequence(self, ticks: np.ndarray) -> np.ndarray:
        mask = np.zeros((self.sys.z.size, len(ticks)))
        for name, slot in self.sys.z.slots.items():
            if name in self.hit_ticks:
                mask[slot.slice, :] = np.isin(ticks, self.hit_ticks[name])
        return mask

    # -- CasADi's variable-step integrator (cvodes) ------------------------------------------
    def _run_cvodes(self) -> Trace:
        sys_ = self.sys
        t, X, Z, P, E = sys_.symbols
        tau, t0, span = ca.SX.sym("tau"), ca.SX.sym("t0"), ca.SX.sym("span")
        f = ca.Function("f", [t, X, Z, P, E], [sys_.XDOT])
        dae = {"x": X, "p": ca.vertcat(t0, span, Z, P, E), "t": tau,
               "ode": span * f(t0 + tau * span, X, Z, P, E)}
        opts = {"abstol": self.s.atol, "reltol": self.s.rtol, "max_num_steps": 10**6}
        x, z, e = self._initial()
        bounds = self.boundaries
        log_times = self.clock.time(self.log_ticks)
        samples = []
        cache = self.sys.cached(("cvodes", self.s.rtol, self.s.atol), dict)
        log = set(self.log_ticks.tolist())
        for i, tick in enumerate(bounds):
            t_a = self.clock.time(int(tick))
            if i:
                z, e = self._instant(int(tick), x, z, e)
            if int(tick) in log:
                samples.append(self._sample(t_a, x, z, e))
            if i == len(bounds) - 1:
                break
            t_b = self.clock.time(int(bounds[i + 1]))
            inside = log_times[(log_times > t_a) & (log_times < t_b)]
            grid = tuple(np.round((inside - t_a) / (t_b - t_a), 15).tolist()) + (1.0,)
            if grid not in cache:
                F = ca.integrator("segment", "cvodes", dae, 0.0, list(grid), opts)
                x0, p = ca.MX.sym("x0", X.shape[0]), ca.MX.sym("p", F.size1_in("p"))
                cache[grid] = FastFunction(ca.Function("segment", [x0, p],
                                                       [F(x0=x0, p=p)["xf"]]))
            try:
                out = cache[grid](x, np.concatenate([[t_a, t_b - t_a], z, self.p, e]))
            except RuntimeError as exc:
                # Locate the failure: scipy integrates the same segment and names the block.
                from scipy.integrate import solve_ivp

                self._scipy_segment(solve_ivp, t_a, t_b, x, z, e, np.zeros(0), [])
                raise SimulationError(f"between t = {t_a:.6g} s and {t_b:.6g} s CVODES "
                                      f"failed: {exc}") from exc
            path = out.reshape(sys_.x.size, -1, order="F")
            if inside.size:
                samples.append(self._samples(inside, path[:, :inside.size], z, e))
            x = path[:, -1]
            self._check(t_b, x, z, e)
        return self._trace(samples, "cvodes")
