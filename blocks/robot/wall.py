"""A rigid surface in the plane as a unilateral spring-damper: the ``wall`` contact profile.

Unlike a prescribed force profile, the wall's force depends on where the arm is and how it
moves, so a collision reaction that backs off also lowers the force.
"""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np

from hrisim.core.block import Block, Param, ParamError, Port
from hrisim.core.registry import register

from .collision import MODEL_PARAM, robot_model


@register
class WallContact(Block):
    """Contact of one point of the arm with a flat wall (spring-damper, push only).

    Inputs: ``q``, ``qdot``.  Outputs: ``tau_ext`` (N m), ``F`` (N, on the arm),
    ``penetration`` (m, > 0 inside the wall).

    With x_c and J_c the position and Jacobian of the contact point (default: the TCP) and n
    the unit normal pointing out of the wall into free space::

        penetration = -(x_c - position) . n
        F           = n max(0, stiffness penetration - damping n . J_c qdot)  if penetration > 0
                    = 0                                                        otherwise
        tau_ext     = J_c^T F

    The force only pushes (it never pulls the arm into the wall, also while leaving) and is
    continuous at first contact. The wall is frictionless.
    """

    type_name = "WallContact"
    summary = "spring-damper wall F = n max(0, k depth - d n.xdot) at a point of the arm"
    params: ClassVar[dict[str, Param]] = {
        "model": MODEL_PARAM,
        "position": Param(doc="a point on the wall", unit="m"),
        "normal": Param(doc="normal pointing out of the wall into free space (normalised)"),
        "stiffness": Param(3000.0, "spring constant of the surface", "N/m"),
        "damping": Param(30.0, "damping of the surface", "N*s/m"),
        "link": Param(None, "link carrying the contact point (default: the last)", kind="count"),
        "s": Param(None, "distance of the point along the link (default: its tip)", "m"),
    }

    def declare(self):
        self.model = robot_model(self)
        n = self.model.n
        for name in ("position", "normal"):
            if self.p[name].size != 2:
                raise ParamError(name, f"{name} must be a 2-D vector [x, y]", "e.g. [0.5, 0]")
        if np.linalg.norm(self.p["normal"]) == 0:
            raise ParamError("normal", "the normal is zero", "e.g. [-1, 0] for a wall at +x")
        if self.p["stiffness"].size != 1 or self.p["stiffness"] < 0:
            raise ParamError("stiffness", "stiffness must be one non-negative number", "3000")
        if self.p["damping"].size != 1 or self.p["damping"] < 0:
            raise ParamError("damping", "damping must be one non-negative number", "30")
        link = n if self.p["link"] is None else self.p["link"]
        if not 1 <= link <= n:
            raise ParamError("link", f"link must be 1..{n}", f"give a link from 1 to {n}")
        self.link = link
        if self.p["s"] is not None and self.p["s"].size != 1:
            raise ParamError("s", "s must be one distance", "e.g. 0.2 m")
        self.d.inputs = {"q": Port(n, "rad"), "qdot": Port(n, "rad/s")}
        self.d.outputs = {"tau_ext": Port(n, "N*m"), "F": Port(2, "N"),
                          "penetration": Port(1, "m")}
        self.d.feedthrough = {"tau_ext": ("q", "qdot"), "F": ("q", "qdot"),
                              "penetration": ("q",)}

    def output(self, t, x, z, u, p):
        theta = ca.DM(self.model.theta)
        s = p["s"] if "s" in p else ca.DM(self.model.params.lengths[self.link - 1])
        point = self.model.point_function(self.link, "position")(u["q"], theta, s)
        J = self.model.point_function(self.link, "jacobian")(u["q"], theta, s)
        normal = ca.vec(p["normal"]) / ca.norm_2(ca.vec(p["normal"]))
        depth = -ca.dot(point - ca.vec(p["position"]), normal)
        push = p["stiffness"] * depth - p["damping"] * ca.dot(normal, ca.mtimes(J, u["qdot"]))
        F = normal * ca.if_else(depth > 0, ca.fmax(push, 0), 0)
        return {"tau_ext": ca.mtimes(J.T, F), "F": F, "penetration": depth}
