"""A rigid surface in the plane as a unilateral spring-damper: the ``wall`` contact profile.

Unlike a prescribed force profile, the wall's force depends on where the arm is and how it
moves, so a collision reaction that backs off also lowers the force. ``WallContact`` is
``ContactForce`` with the profile ``wall`` added (and chosen by default); the prescribed
profiles step, pulse and ramp stay available.
"""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np

from hrisim.core.block import Param, ParamError, Port
from hrisim.core.registry import register

from .contact import ContactForce


@register
class WallContact(ContactForce):
    """Contact of one point of the arm with a flat wall (spring-damper, push only).

    Inputs: ``q`` (rad), ``qdot`` (rad/s).  Outputs: ``tau_ext`` (N m), ``F`` (N, on the
    arm) and, for the wall, ``penetration`` (m, > 0 inside the wall); all feed through from
    q and qdot (penetration from q only).

    With x_c and v_c = J_c qdot the position and velocity of the contact point (default: the
    TCP; ``link`` and ``s`` as in ContactForce) and n the unit normal pointing out of the
    wall into free space::

        penetration = -(x_c - position) . n
        F           = n max(0, stiffness penetration - damping n . v_c)  if penetration > 0
                    = 0                                                   otherwise
        tau_ext     = J_c^T F

    A Kelvin-Voigt surface: the force only pushes (it never pulls the arm into the wall,
    also while leaving, when the damping term would), and at first contact it starts at
    damping times the approach speed. The wall is frictionless. ``profile: step | pulse | ramp``
    gives ContactForce's prescribed forces instead.
    """

    type_name = "WallContact"
    summary = "spring-damper wall F = n max(0, k depth - d n.v) at a point of the arm"
    PROFILES: ClassVar[dict[str, tuple[str, ...]]] = {**ContactForce.PROFILES,
                                                      "wall": ("q", "qdot")}
    WALL: ClassVar[tuple[str, ...]] = ("position", "normal", "stiffness", "damping")
    params: ClassVar[dict[str, Param]] = {
        **ContactForce.params,
        "profile": Param("wall", "wall, or a prescribed force: step, pulse or ramp",
                         kind="text"),
        "position": Param(None, "a point on the wall's surface [x, y]", "m"),
        "normal": Param(None, "normal [nx, ny] pointing out of the wall into free space "
                        "(normalised by the block)"),
        "stiffness": Param(3000.0, "spring constant of the surface", "N/m"),
        "damping": Param(30.0, "damping of the surface", "N*s/m"),
    }

    def declare(self):
        super().declare()
        if self.p["profile"] != "wall":
            return
        for name in ("position", "normal"):
            if self.p[name] is None or np.size(self.p[name]) != 2:
                raise ParamError(name, f"the wall needs {name} as a 2-D vector [x, y]",
                                 "e.g. position: [0.5, 0], normal: [-1, 0]")
        if np.linalg.norm(self.p["normal"]) == 0:
            raise ParamError("normal", "the normal is zero", "e.g. [-1, 0] for a wall at +x")
        for name in ("stiffness", "damping"):
            if np.size(self.p[name]) != 1 or float(self.p[name]) < 0:
                raise ParamError(name, f"{name} must be one non-negative number",
                                 "e.g. stiffness: 3000, damping: 30")
        self.d.outputs["penetration"] = Port(1, "m", doc="depth of the point inside the wall")
        self.d.feedthrough["penetration"] = ("q",)

    def tunables(self):
        out = super().tunables()
        if self.p["profile"] == "wall":
            out.update({name: np.atleast_1d(self.p[name]).astype(float) for name in self.WALL})
        return out

    def events_wall(self) -> list[float]:
        return []

    def _depth(self, x_c, p):
        normal = ca.vec(p["normal"]) / ca.norm_2(ca.vec(p["normal"]))
        return normal, -ca.dot(x_c - ca.vec(p["position"]), normal)

    def force_wall(self, t, x_c, v_c, p):
        normal, depth = self._depth(x_c, p)
        push = p["stiffness"] * depth - p["damping"] * ca.dot(normal, v_c)
        return normal * ca.if_else(depth > 0, ca.fmax(push, 0), 0)

    def output(self, t, x, z, u, p):
        out = super().output(t, x, z, u, p)
        if self.p["profile"] == "wall":
            out["penetration"] = self._depth(self.point(u["q"], p)[0], p)[1]
        return out
