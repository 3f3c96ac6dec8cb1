"""Exact linearisation of a diagram as python-control ``StateSpace`` models with signal names.

``linearize(diagram, inputs, outputs)`` gives dx = A dx + B dw, dy = C dx + D dw around an
operating point, ``w`` an additive signal at the chosen input ports (analysis points) and
``y`` the chosen output ports. A diagram with sampled blocks gives the discrete-time model of
its period map (``dt`` = the period; see :mod:`.sampled`). Time-varying sources are frozen at
the point and table sources (noise) read their mean (see :mod:`.model`). Names keep hrisim's
spelling with '/' for '.', which python-control reserves (``robot.q[0]`` -> ``robot/q[0]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from .model import EquationModel, LinearizationError
from .point import EQUILIBRIUM_TOLERANCE, OperatingPoint, newton, trajectory_point
from .sampled import SUBSTEP, PeriodMap, Schedule, schedule, zoh_composition

__all__ = ["EQUILIBRIUM_TOLERANCE", "Linearization", "LinearizationError", "OperatingPoint",
           "control_names", "linearize", "pole_table"]


@dataclass
class Linearization:
    """What :func:`linearize` found.

    ``ss``: the model from ``inputs`` to ``outputs`` (continuous, or discrete with ``dt``);
    ``loop``: the closed loop from the opening's injection to the signal returning there
    (None without ``loop``; :mod:`hrisim.analysis.loops` turns it into L, S and margins);
    ``point``: the operating point; ``rates``: block -> (period, offset) of the sampled
    blocks; ``tables``: the noise sources read at their mean; ``zoh_check``: for one rate at
    a rest point, max |A - A_zoh| against the zero-order-hold composition.
    """

    ss: object
    point: OperatingPoint
    loop: object = None
    loop_name: str | None = None
    rates: dict = field(default_factory=dict)
    tables: list = field(default_factory=list)
    dropped_states: list = field(default_factory=list)
    zoh_check: float | None = None

    @property
    def dt(self) -> float:
        return float(self.ss.dt or 0.0)

    def poles(self) -> list[dict]:
        return pole_table(np.linalg.eigvals(np.asarray(self.ss.A, dtype=float)), self.dt)

    @property
    def stable(self) -> bool:
        """Asymptotically stable: every |z| < 1, or Re s < 0, by more than 1e-9 (a pole on
        the boundary, such as a free self-motion, is not stable)."""
        return is_stable(np.linalg.eigvals(np.asarray(self.ss.A, dtype=float)), self.dt)


def is_stable(poles, dt: float = 0.0) -> bool:
    poles = np.atleast_1d(poles)
    if dt:
        return bool(np.all(np.abs(poles) < 1.0 - 1e-9))
    return bool(np.all(poles.real < -1e-9 * np.maximum(1.0, np.abs(poles))))


def pole_table(poles, dt: float = 0.0) -> list[dict]:
    """Each pole with omega = |s| and zeta = -Re(s) / |s|; for dt > 0 the pole is z and
    s = ln(z) / dt its continuous equivalent (z = 0, a deadbeat state, has no s)."""
    rows = []
    for p in sorted(np.atleast_1d(poles), key=lambda c: (-abs(c), c.imag)):
        row = {"re": float(p.real), "im": float(p.imag)}
        s = p
        if dt:
            row["z_abs"] = float(abs(p))
            s = np.log(complex(p)) / dt if abs(p) > 1e-12 else complex(-np.inf, 0.0)
            row["s_re"], row["s_im"] = float(s.real), float(s.imag)
        omega = abs(s)
        row["omega"] = float(omega)
        row["zeta"] = float(-s.real / omega) if 0 < omega < np.inf else (1.0 if omega else None)
        rows.append(row)
    return rows


def control_names(names: list[str]) -> list[str]:
    """hrisim signal names as python-control accepts them ('.' -> '/')."""
    return [n.replace(".", "/") for n in names]


def linearize(diagram, inputs=(), outputs=(), at=None, equilibrium: bool = False,
              loop: str | None = None, holds: str = "sampled",
              substep: float = SUBSTEP) -> Linearization:
    """Linearise ``diagram`` from ``inputs`` (input ports) to ``outputs`` (output ports).

    Parameters
    ----------
    diagram : a :class:`~hrisim.core.diagram.Diagram` or the path of a diagram file
    inputs : input ports ``block.port`` where a perturbation enters
    outputs : output ports ``block.port``
    at : None (the initial state), ``{"block.param": value}`` (the initial state with these
        parameter values), a time T in seconds (the state at T on the trajectory) or the
        :class:`OperatingPoint` of another linearisation of this diagram
    equilibrium : solve for the equilibrium (the fixed point of the period map) from there;
        done anyway when a time-varying source had to be frozen
    loop : ``block.port`` where a loop is opened (an input port, or an output port and all
        it drives)
    holds : ``sampled`` (the period map) or ``continuous`` (every ZeroOrderHold taken as a
        wire: the continuous design the sampled loop approximates)
    substep : largest RK4 step inside a period (s)

    Returns
    -------
    :class:`Linearization`
    """
    from hrisim.core.diagram import Diagram, load

    if not isinstance(diagram, Diagram):
        diagram = load(Path(diagram))
    how, t, x, z = "initial", 0.0, None, None
    if isinstance(at, OperatingPoint):
        how, t, x, z = at.how, at.t, at.x, at.z
    elif isinstance(at, dict) and at:
        diagram = load(diagram.path, diagram.variant, {**diagram.overrides, **at},
                       trust=diagram.trust)
        how = "at"
    elif isinstance(at, (int, float)) and not isinstance(at, bool):
        how, t = "time", float(at)
        x, z = trajectory_point(diagram, t)
    if outputs and not inputs:
        raise LinearizationError("outputs need at least one input port: python-control has "
                                 "no model with outputs and no inputs")
    model = EquationModel(diagram, inputs, outputs, loop, t, x, z)
    if holds == "continuous":
        _hold_as_wire(model)
    elif holds != "sampled":
        raise LinearizationError(f"holds must be 'sampled' or 'continuous', not '{holds}'")
    sched = schedule(model)
    notes = []
    if model.frozen and not equilibrium:
        equilibrium = True
        notes.append("the loop with its time-varying inputs frozen is linearised at its own "
                     "equilibrium, found by Newton from the point where they were frozen")
    z_at = model.z_at if sched else np.zeros(0)
    v = np.concatenate([model.x_live, z_at])
    lin = _Sampled(model, sched, substep) if sched else _Continuous(model)
    start = how
    newton_info = None
    if equilibrium:
        found = {"converged": False}
        if sched:  # a rest point of the loop with its holds as wires is a fixed point
            start_v = _continuous_start(diagram, inputs, outputs, t, x, z, model, v)
            if start_v is not None:
                found = newton(lin.residual, start_v)
                if found["converged"]:
                    notes.append("the fixed point was searched from the equilibrium of the "
                                 "loop with its holds taken as wires")
        if not found["converged"]:
            found = newton(lin.residual, v)
        newton_info = {"start": start, "converged": found["converged"],
                       "iterations": found["iterations"], "residual": found["residual"]}
        if found["converged"]:
            v, how = found["v"], "equilibrium"
        else:
            notes.append(f"Newton did not converge from the {start} point "
                         f"({found['iterations']} iterations, |residual| = "
                         f"{found['residual']:.3g}); linearised at the {start} point")
    ss, closed_loop, rest = lin.models(v)
    nx = model.xs.numel()
    point = OperatingPoint(how, model.full_state(v[:nx]), v[nx:] if sched else model.z_at,
                           v, t, rest, {k: np.asarray(val) for k, val in
                                     model.frozen_values.items()}, newton_info, notes)
    check = None
    if sched and len(sched.instants) == 1 and \
            float(np.linalg.norm(np.asarray(model.f(v[:nx], v[nx:], 0)))) < 1e-9:
        check = float(np.max(np.abs(np.asarray(ss.A) - zoh_composition(model, v,
                                                                         sched.period))))
    return Linearization(ss, point, closed_loop, loop, sched.rates if sched else {},
                         list(model.system.tables), model.dropped_states, check)


def _continuous_start(diagram, inputs, outputs, t, x, z, model, v) -> np.ndarray | None:
    """A start for the fixed point of the period map: the equilibrium of the loop with its
    holds taken as wires, with each hold at the value it samples there."""
    wired = EquationModel(diagram, inputs, outputs, None, t, x, z)
    try:
        _hold_as_wire(wired)
    except LinearizationError:
        return None
    found = newton(_Continuous(wired).residual, v[:wired.xs.numel()])
    if not found["converged"]:
        return None
    nx = found["v"].size
    held = np.asarray(model.g(found["v"], v[nx:], np.zeros(model.ws.numel()))).reshape(-1)
    return np.concatenate([found["v"], held])


def _hold_as_wire(model: EquationModel) -> None:
    """Replace every held value z by what the hold samples, z = g(x, z, w) (out = in)."""
    blocks, system = model.diagram.blocks, model.system
    others = [n for n in system.z.slots if blocks[n].type_name != "ZeroOrderHold"]
    if others:
        raise LinearizationError(f"{', '.join(others)} {'is' if len(others) == 1 else 'are'} "
                                 "not a ZeroOrderHold: the diagram has no continuous "
                                 "counterpart")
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


class _Continuous:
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

    def _eval(self, v):
        z = self.model.z_at
        return [np.asarray(m) for m in self.fn(v, z, np.zeros(self.model.ws.numel()))]

    def residual(self, v):
        out = self._eval(v)
        return out[0].reshape(-1), out[1]

    def models(self, v):
        out = self._eval(v)
        _check_finite(self.model, v, self.model.z_at, out)
        A, Bw, C, Dw = out[1], out[2], out[4], out[5]
        return _assemble(self.model, A, Bw, C, Dw, out[6:] if self.model.loop else None, 0.0,
                         float(np.linalg.norm(out[0])))


class _Sampled:
    """The period map Phi(v, w): its Jacobians at a point, and r = Phi(v) - v for Newton."""

    def __init__(self, model: EquationModel, sched: Schedule, substep: float):
        self.model, self.sched = model, sched
        self.map = PeriodMap(model, sched, substep)
        self.residual = self.map.residual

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
