"""Continuous-time blocks: Integrator, TransferFunction."""

from __future__ import annotations

import casadi as ca
import numpy as np

from hrisim.core.block import Block, Param, ParamError, Port
from hrisim.core.registry import register


@register
class Integrator(Block):
    """Integrator.

    Inputs: ``in``.  Outputs: ``out`` (no direct feedthrough).
    Equation: d(out)/dt = in, out(0) = x0.
    """

    type_name = "Integrator"
    summary = "integrator d(out)/dt = in, out(0) = x0"
    params = {"x0": Param(0.0, "initial value (its length sets the size)")}

    def declare(self):
        n = self.p["x0"].size
        self.d.inputs = {"in": Port(n)}
        self.d.outputs = {"out": Port(n)}
        self.d.feedthrough = {"out": ()}
        self.d.x0 = self.p["x0"].reshape(-1)

    def output(self, t, x, z, u, p):
        return {"out": x}

    def derivative(self, t, x, z, u, p):
        return u["in"]


@register
class TransferFunction(Block):
    """Proper SISO transfer function applied to each element of the input.

    Inputs: ``in``.  Outputs: ``out``.
    Equation: out(s) = (b_0 s^m + ... + b_m) / (a_0 s^n + ... + a_n) in(s), m <= n,
    realised in controllable canonical form with zero initial state.
    """

    type_name = "TransferFunction"
    summary = "transfer function num(s)/den(s), elementwise, zero initial state"
    params = {
        "num": Param(doc="numerator coefficients, highest power first"),
        "den": Param(doc="denominator coefficients, highest power first"),
        "size": Param(1, "number of channels", kind="count"),
    }

    def declare(self):
        num, den = np.atleast_1d(self.p["num"]), np.atleast_1d(self.p["den"])
        if den[0] == 0 or num.size > den.size:
            raise ParamError("den", "the transfer function must be proper with den[0] != 0",
                             "give at most as many numerator as denominator coefficients")
        self.order = den.size - 1
        n = self.p["size"]
        self.d.inputs = {"in": Port(n)}
        self.d.outputs = {"out": Port(n)}
        self.d.feedthrough = {"out": ("in",) if num.size == den.size else ()}
        self.d.x0 = np.zeros(self.order * n)

    def _coefficients(self, p):
        den = ca.vec(p["den"]) / p["den"][0]
        num = ca.vertcat(ca.DM.zeros(self.order + 1 - self.p["num"].size), ca.vec(p["num"]))
        num = num / p["den"][0]
        return num, den

    def output(self, t, x, z, u, p):
        num, den = self._coefficients(p)
        n = self.p["size"]
        states = ca.reshape(x, self.order, n) if self.order else ca.SX(0, n)
        feed = num[0]
        c = num[1:] - feed * den[1:]
        return {"out": ca.mtimes(states.T, c[::-1]) + feed * u["in"] if self.order
                else feed * u["in"]}

    def derivative(self, t, x, z, u, p):
        _, den = self._coefficients(p)
        n = self.p["size"]
        states = ca.reshape(x, self.order, n)
        top = -ca.mtimes(den[1:][::-1].T, states) + u["in"].T
        shifted = ca.vertcat(states[1:, :], top)
        return ca.vec(shifted)
