"""Exact linearisation of a diagram with CasADi Jacobians, as a python-control StateSpace.

The model is dx = A dx + B dw, dy = C dx + D dw around an operating point, where ``w`` is an
additive signal injected at the chosen input ports (Simulink's analysis points) and ``y`` the
chosen output ports. Discrete states are held at their initial values and table sources
(noise) read zero. States, inputs and outputs keep their hrisim names, written with '/' where
hrisim writes '.', since python-control reserves '.' (``robot.q[0]`` -> ``robot/q[0]``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .system import System


@dataclass
class OperatingPoint:
    """Where a diagram was linearised and how far from an equilibrium that is."""

    x: np.ndarray
    xdot_norm: float
    is_equilibrium: bool


def state_names(system: System) -> list[str]:
    """``block.name`` of every continuous state (blocks may name theirs: ``state_names()``)."""
    names = []
    for name, slot in system.x.slots.items():
        own = getattr(system.blocks[name], "state_names", None)
        local = own() if own else [f"x[{i}]" for i in range(slot.size)]
        names += [f"{name}.{n}" for n in local]
    return names


def _signal_names(system: System, ports, kind: str) -> list[str]:
    sizes = system.w.slots if kind == "in" else system.y.slots
    return [f"{b}.{p}[{i}]" for b, p in ports for i in range(sizes[(b, p)].size)]


def linearize(diagram, inputs: list[str], outputs: list[str], equilibrium: bool = False,
              tolerance: float = 1e-8):
    """Linearise ``diagram`` from ``inputs`` (input ports) to ``outputs`` (output ports).

    Parameters
    ----------
    diagram : a loaded :class:`~hrisim.core.diagram.Diagram` (its initial state is the point)
    inputs : input ports ``block.port`` where a perturbation enters (may be empty)
    outputs : output ports ``block.port``
    equilibrium : search the equilibrium xdot = 0 (Newton) starting from the initial state

    Returns
    -------
    (control.StateSpace, OperatingPoint)
    """
    import control

    in_ports = [_split_port(s) for s in inputs]
    out_ports = [diagram.resolve_signal(s) for s in outputs]
    system = System(diagram.graph, set(), diagram.loaded.places, tuple(in_ports))
    system.blocks = diagram.blocks
    t, X, Z, P, E = system.symbols
    W = system.W
    y = ca.vertcat(*(system.signals[key] for key in out_ports))
    system.disabled = set(diagram.disabled)
    p0 = system.p0()
    z0, e0 = system.z0(), np.zeros(system.e.size)
    x0 = system.x0()
    if equilibrium:
        x0 = _equilibrium(system, x0, z0, p0, e0)
    xdot = ca.Function("xdot", [X, W, t, Z, P, E], [system.XDOT])
    xdot_norm = float(np.linalg.norm(np.asarray(xdot(x0, 0, 0, z0, p0, e0))))
    if xdot_norm > tolerance:
        warnings.warn(f"linearising at a point that is not an equilibrium (|xdot| = "
                      f"{xdot_norm:.3g}); the model describes deviations along a moving "
                      "trajectory only to first order", stacklevel=2)
    jac = ca.Function("linear_model", [X, W, t, Z, P, E],
                      [ca.jacobian(system.XDOT, X), ca.jacobian(system.XDOT, W),
                       ca.jacobian(y, X), ca.jacobian(y, W)])
    A, B, C, D = (np.asarray(m) for m in jac(x0, np.zeros(system.w.size), 0, z0, p0, e0))
    ss = control.ss(A, B, C, D, states=control_names(state_names(system)),
                    inputs=control_names(_signal_names(system, in_ports, "in")),
                    outputs=control_names(_signal_names(system, out_ports, "out")))
    return ss, OperatingPoint(x0, xdot_norm, xdot_norm <= tolerance)


def control_names(names: list[str]) -> list[str]:
    """hrisim signal names as python-control accepts them ('.' -> '/')."""
    return [n.replace(".", "/") for n in names]


def _split_port(text: str) -> tuple[str, str]:
    block, _, port = text.rpartition(".")
    return block, port


def _equilibrium(system: System, x0, z0, p0, e0) -> np.ndarray:
    t, X, Z, P, E = system.symbols
    residual = ca.Function("residual", [X, ca.vertcat(Z, P, E)],
                           [ca.substitute(system.XDOT, ca.vertcat(t, system.W),
                                          ca.DM.zeros(1 + system.w.size))])
    solver = ca.rootfinder("equilibrium", "newton", residual, {"error_on_fail": False})
    return np.asarray(solver(x0, np.concatenate([z0, p0, e0]))).reshape(-1)
