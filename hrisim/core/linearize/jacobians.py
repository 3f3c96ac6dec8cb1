"""The linear model at a point: Jacobians of a continuous model or of the period map, as
python-control ``StateSpace`` objects, and the residual Newton solves for a rest point."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .model import EquationModel, LinearizationError
from .point import newton
from .sampled import PeriodMap, Schedule

FLOW_BLOCK = 500
"""Periods per call when :meth:`Sampled.flow` follows a long motion: CasADi builds a
``mapaccum`` of n periods in a time that grows faster than n (9 s for 10,000 periods of the
sampled joint PD, 0.13 s for 500), while calling it costs the same per period."""


def control_names(names: list[str]) -> list[str]:
    """hrisim signal names as python-control accepts them ('.' -> '/')."""
    return [n.replace(".", "/") for n in names]


def continuous_start(diagram, inputs, outputs, t, x, z, model, v) -> np.ndarray | None:
    """A start for the fixed point of the period map: the equilibrium of the loop with its
    holds taken as wires, with each hold at the value it samples there."""
    wired = EquationModel(diagram, inputs, outputs, None, t, x, z)
    try:
        hold_as_wire(wired)
    except LinearizationError:
        return None
    found = newton(Continuous(wired).residual, v[:wired.xs.numel()])
    if not found["converged"]:
        return None
    nx = found["v"].size
    held = np.asarray(model.g(found["v"], v[nx:], np.zeros(model.ws.numel()))).reshape(-1)
    return np.concatenate([found["v"], held])


def hold_as_wire(model: EquationModel) -> None:
    """Replace every held value z by what the hold samples, z = g(x, z, w) (out = in)."""
    blocks, system = model.diagram.blocks, model.system
    others = [n for n in system.z.slots if not blocks[n].holds]
    if others:
        raise LinearizationError(f"{', '.join(others)} {'is' if len(others) == 1 else 'are'} "
                                 "not a hold (such as ZeroOrderHold): the diagram has no "
                                 "continuous counterpart")
    xs, zs, ws = model.xs, system.symbols[2], model.ws
    held = model.g(xs, zs, ws)
    for _ in range(system.z.size):
        held = ca.substitute(held, zs, held)
    if ca.depends_on(held, zs):
        raise LinearizationError("the holds feed each other in a loop: no continuous "
                                 "counterpart")
    for name in ("f", "h"):
        fn = getattr(model, name)
        setattr(model, name, ca.Function(name, [xs, zs, ws], [fn(xs, held, ws)]))
    if model.loop:
        back = model.loop.back
        model.loop.back = ca.Function("back", [xs, zs, ws], [back(xs, held, ws)])
    system.z = type(system.z)()  # no discrete state left


class Continuous:
    """xdot = f(x, w): the Jacobians at a point, and r = f for Newton."""

    def __init__(self, model: EquationModel):
        self.model = model
        xs, zs, ws = model.xs, model.system.symbols[2], model.ws
        f, h = model.f(xs, zs, ws), model.h(xs, zs, ws)
        outs = [f, ca.jacobian(f, xs), ca.jacobian(f, ws), h, ca.jacobian(h, xs),
                ca.jacobian(h, ws)]
        if model.loop:
            back = model.loop.back(xs, zs, ws)
            outs += [back, ca.jacobian(back, xs), ca.jacobian(back, ws)]
        self.fn = ca.Function("continuous_jacobians", [xs, zs, ws], outs)
        self._flow = None

    def _eval(self, v):
        z = self.model.z_at
        return [np.asarray(m) for m in self.fn(v, z, np.zeros(self.model.ws.numel()))]

    def residual(self, v):
        out = self._eval(v)
        return out[0].reshape(-1), out[1]

    def rate(self, v) -> float:
        """|xdot| at ``v``."""
        return float(np.linalg.norm(self._eval(v)[0]))

    def flow(self, v, duration: float) -> tuple[np.ndarray, float]:
        """The state ``duration`` seconds on from ``v`` (cvodes), and that duration."""
        if self._flow is None:
            xs, model = self.model.xs, self.model
            ode = model.f(xs, ca.DM(model.z_at), ca.DM.zeros(model.ws.numel()))
            self._flow = lambda T: ca.integrator("settle", "cvodes", {"x": xs, "ode": ode},
                                                 0.0, T, {"reltol": 1e-10, "abstol": 1e-12,
                                                  "max_num_steps": 100000,
                                                  "disable_internal_warnings": True})
        try:
            end = self._flow(duration)(x0=v)["xf"]
        except RuntimeError:  # cvodes gave up: the motion is not followed further
            return np.full(np.size(v), np.nan), duration
        return np.asarray(end).reshape(-1), duration

    def models(self, v):
        out = self._eval(v)
        _check_finite(self.model, v, self.model.z_at, out)
        A, Bw, C, Dw = out[1], out[2], out[4], out[5]
        return _assemble(self.model, A, Bw, C, Dw, out[6:] if self.model.loop else None, 0.0,
                         float(np.linalg.norm(out[0])))


class Sampled:
    """The period map Phi(v, w): its Jacobians at a point, and r = Phi(v) - v for Newton."""

    def __init__(self, model: EquationModel, sched: Schedule, substep: float,
                 integrator: str = "rk4"):
        self.model, self.sched = model, sched
        self.map = PeriodMap(model, sched, substep, integrator)
        self.residual = self.map.residual
        self._blocks: dict[int, ca.Function] = {}  # the period map accumulated n times

    def rate(self, v) -> float:
        """|v_k+1 - v_k| / H over one period from ``v``."""
        return float(np.linalg.norm(self.residual(v)[0])) / self.sched.period

    def flow(self, v, duration: float) -> tuple[np.ndarray, float]:
        """The state a whole number of periods (at least ``duration``) on from ``v``, by the
        period map, and the time that took."""
        count = max(1, int(np.ceil(duration / self.sched.period - 1e-9)))
        whole, rest = divmod(count, FLOW_BLOCK)
        end = np.asarray(v, dtype=float)
        for size in [FLOW_BLOCK] * whole + [rest] * bool(rest):
            end = np.asarray(self._block(size)(end, np.zeros((self.model.ws.numel(), size))))
            end = end[:, -1]
            if not np.all(np.isfinite(end)):
                break
        return end, count * self.sched.period

    def _block(self, size: int) -> ca.Function:
        """``(v, w[:, :size]) -> v`` after each of ``size`` periods."""
        if size not in self._blocks:
            self._blocks[size] = self.map.phi.mapaccum("settle", size)
        return self._blocks[size]

    def models(self, v):
        out = self.map.evaluate(v)
        nx = self.model.xs.numel()
        _check_finite(self.model, v[:nx], v[nx:], out)
        rest = float(np.linalg.norm(out[0].reshape(-1) - v)) / self.sched.period
        return _assemble(self.model, out[1], out[2], out[4], out[5],
                         out[6:] if self.model.loop else None, self.sched.period, rest)


def _check_finite(model: EquationModel, x, z, matrices) -> None:
    if all(np.all(np.isfinite(m)) for m in matrices):
        return
    where = model.nan_source(x, z, np.zeros(model.ws.numel()))
    raise LinearizationError(f"the linear model is not finite (NaN or Inf) at the operating "
                             f"point: it first appears at {where}; a singular configuration "
                             "or a division by zero there? Choose another point (--at)")


def _assemble(model: EquationModel, A, Bw, C, Dw, loop, dt: float, rest: float):
    import control

    S_in = model.input_matrix()
    n, nw = np.asarray(A).shape[0], S_in.shape[0]
    Bw = np.asarray(Bw).reshape(n, nw)
    C = np.asarray(C).reshape(-1, n)
    Dw = np.asarray(Dw).reshape(C.shape[0], nw)
    states = control_names(model.state_labels())
    ss = control.ss(A, Bw @ S_in, C, Dw @ S_in, dt, states=states,
                    inputs=control_names(model.input_labels()),
                    outputs=control_names(model.output_labels()))
    closed = None
    if loop is not None:
        E = model.loop.inject
        names = control_names(model.loop.labels)
        m = E.shape[1]
        closed = control.ss(A, Bw @ E, np.asarray(loop[1]).reshape(m, n),
                            np.asarray(loop[2]).reshape(m, nw) @ E, dt, states=states,
                            inputs=[f"{n}/in" for n in names], outputs=names)
    return ss, closed, rest
