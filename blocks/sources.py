"""Signal sources: Constant, Step, Ramp, Sine."""

from __future__ import annotations

import casadi as ca

from hrisim.core.block import Block, Param, Port
from hrisim.core.registry import register


def _width(*values) -> int:
    return max(v.size for v in values)


@register
class Constant(Block):
    """Constant value.

    Outputs: ``y`` (size of ``value``).  Equation: y = value.
    """

    type_name = "Constant"
    summary = "constant value y = value"
    params = {"value": Param(doc="the value (scalar, vector)")}

    def declare(self):
        self.d.outputs = {"y": Port(self.p["value"].size)}

    def output(self, t, x, z, u, p):
        return {"y": ca.vec(p["value"])}


@register
class Step(Block):
    """Step in time.

    Outputs: ``y``.  Equation: y = before for t < t_step, y = after for t >= t_step.
    """

    type_name = "Step"
    summary = "step y = before (t < t_step), after (t >= t_step)"
    params = {
        "t_step": Param(1.0, "step time", "s"),
        "before": Param(0.0, "value before the step"),
        "after": Param(1.0, "value from the step on"),
    }

    def declare(self):
        self.d.outputs = {"y": Port(_width(self.p["before"], self.p["after"]))}

    def time_events(self):
        return [float(self.p["t_step"])]

    def output(self, t, x, z, u, p):
        n = self.d.outputs["y"].size
        before = ca.repmat(ca.vec(p["before"]), n // p["before"].numel(), 1)
        after = ca.repmat(ca.vec(p["after"]), n // p["after"].numel(), 1)
        return {"y": ca.if_else(t >= p["t_step"], after, before)}


@register
class Ramp(Block):
    """Ramp in time.

    Outputs: ``y``.  Equation: y = initial + slope * max(t - t_start, 0).
    """

    type_name = "Ramp"
    summary = "ramp y = initial + slope * max(t - t_start, 0)"
    params = {
        "slope": Param(1.0, "slope per second"),
        "t_start": Param(0.0, "start time", "s"),
        "initial": Param(0.0, "value before the start"),
    }

    def declare(self):
        self.d.outputs = {"y": Port(_width(self.p["slope"], self.p["initial"]))}

    def time_events(self):
        return [float(self.p["t_start"])]

    def output(self, t, x, z, u, p):
        return {"y": ca.vec(p["initial"]) + ca.vec(p["slope"]) * ca.fmax(t - p["t_start"], 0)}


@register
class Sine(Block):
    """Sine wave.

    Outputs: ``y``.  Equation: y = bias + amplitude * sin(2 pi frequency t + phase).
    """

    type_name = "Sine"
    summary = "sine y = bias + amplitude sin(2 pi f t + phase)"
    params = {
        "amplitude": Param(1.0, "amplitude"),
        "frequency": Param(1.0, "frequency", "Hz"),
        "phase": Param(0.0, "phase", "rad"),
        "bias": Param(0.0, "offset"),
    }

    def declare(self):
        self.d.outputs = {"y": Port(_width(*(self.p[k] for k in self.params)))}

    def output(self, t, x, z, u, p):
        angle = 2 * ca.pi * ca.vec(p["frequency"]) * t + ca.vec(p["phase"])
        return {"y": ca.vec(p["bias"]) + ca.vec(p["amplitude"]) * ca.sin(angle)}
