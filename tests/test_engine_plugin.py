"""User code for the engine tests: block classes and Python callbacks named from diagrams.

Diagrams reach this module as ``test_engine_plugin`` (the tests folder is on the path):
``imports: [test_engine_plugin]`` registers :class:`AffineBlock` as ``type: TestAffine``;
:class:`CubeBlock` is not registered and is named as ``type: test_engine_plugin.CubeBlock``.
"""

from __future__ import annotations

import math

from hrisim.core.block import Block, Param, Port
from hrisim.core.registry import register


@register
class AffineBlock(Block):
    """out = a * in + b (elementwise)."""

    type_name = "TestAffine"
    summary = "test block out = a in + b"
    params = {"a": Param(1.0, "slope"), "b": Param(0.0, "offset")}

    def declare(self):
        self.d.inputs = {"in": Port(1)}
        self.d.outputs = {"out": Port(1)}

    def output(self, t, x, z, u, p):
        return {"out": p["a"] * u["in"] + p["b"]}


class CubeBlock(Block):
    """out = in ** 3 (not registered: named by its module path)."""

    type_name = "TestCube"
    summary = "test block out = in^3"
    params = {}

    def declare(self):
        self.d.inputs = {"in": Port(1)}
        self.d.outputs = {"out": Port(1)}

    def output(self, t, x, z, u, p):
        return {"out": u["in"] ** 3}


def square_and_time(t, u):
    """Callback: y = u^2 and w = [t, 2 t]."""
    return {"y": u[0] ** 2, "w": [t, 2.0 * t]}


def nan_after_half(t, u):
    """Callback: y = u until t = 0.5 s, then NaN."""
    return {"y": u[0] if t < 0.5 else math.nan}
