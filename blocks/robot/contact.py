"""A prescribed contact force at a point of the arm, mapped to joint torques (eq. 9a).

Each force profile is a method ``force_<profile>(t, x_c, v_c, p)`` returning the 2-D force
F (a CasADi column) from the time, the position x_c and velocity v_c of the contact point
and the tunables p; ``PROFILES`` says which inputs each profile's force reads (for the
feedthrough) and ``events_<profile>()`` may list its switching times. A subclass adds a
profile by extending ``PROFILES`` and ``params`` and writing the two methods.
"""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np

from hrisim.core.block import Param, ParamError, Port
from hrisim.core.registry import register

from .common import MODEL, RobotBlock


@register
class ContactForce(RobotBlock):
    """External force on a point of the arm, as joint torques.

    Inputs: ``q`` (rad), ``qdot`` (rad/s).  Outputs: ``tau_ext`` (N m), ``F`` (N, the force
    on the arm). tau_ext feeds through from q (and whatever the profile reads), F from the
    profile's inputs only (none for step, ramp and pulse).

    Equation: tau_ext = J_c(q)^T F(t) with J_c the Jacobian of the point at distance ``s``
    along link ``link`` (default: the tip of the last link, the TCP). Profiles, with the
    window w(t) = 1 for t_on <= t < t_off (t_off null: never off)::

        step    F(t) = F w(t)
        pulse   F(t) = F w(t)                        (t_off required)
        ramp    F(t) = F min(1, (t - t_on) / duration) w(t)

    The switching times are time events, so integrators stop exactly there.
    """

    type_name = "ContactForce"
    summary = "prescribed force F(t) at a point of the arm, tau_ext = J_c^T F"
    PROFILES: ClassVar[dict[str, tuple[str, ...]]] = {"step": (), "pulse": (), "ramp": ()}
    params = {
        "model": MODEL,
        "profile": Param("step", "force profile: step, pulse or ramp", kind="text"),
        "F": Param([0.0, 0.0], "force [Fx, Fy] on the arm", "N"),
        "t_on": Param(0.0, "time the force starts", "s"),
        "t_off": Param(None, "time the force stops (null: never; required by pulse)", "s"),
        "duration": Param(1.0, "rise time of the ramp", "s"),
        "link": Param(None, "link carrying the contact point (1-based; default: the last)",
                      kind="count"),
        "s": Param(None, "distance of the point from the link's joint (default: the link's "
                   "length)", "m"),
    }

    def declare(self):
        self.load_model()
        n = self.n
        profile = self.p["profile"]
        if profile not in self.PROFILES:
            raise ParamError("profile", f"'{profile}' is not a contact profile",
                             f"use one of: {', '.join(self.PROFILES)}")
        self.link = n if self.p["link"] is None else self.p["link"]
        if not 1 <= self.link <= n:
            raise ParamError("link", f"link {self.link} does not exist", f"give 1..{n}")
        for name in ("t_on", "t_off", "duration", "s"):
            if self.p[name] is not None and np.size(self.p[name]) != 1:
                raise ParamError(name, f"{name} must be one number")
        if np.size(self.p["F"]) != 2:
            raise ParamError("F", "F must be a 2-D force [Fx, Fy]", "e.g. F: [0, -10]")
        if profile == "pulse" and self.p["t_off"] is None:
            raise ParamError("t_off", "a pulse needs t_off", "e.g. t_off: 2 s")
        if profile == "ramp" and float(self.p["duration"]) <= 0:
            raise ParamError("duration", "the ramp duration must be positive", "e.g. 1 s")
        reads = self.PROFILES[profile]
        self.d.inputs = {"q": Port(n, "rad"), "qdot": Port(n, "rad/s")}
        self.d.outputs = {"tau_ext": Port(n, "N*m"), "F": Port(2, "N")}
        self.d.feedthrough = {"tau_ext": tuple(dict.fromkeys(("q", *reads))), "F": reads}

    def tunables(self):
        out = {**self.model_tunables(),
               "F": np.asarray(self.p["F"], dtype=float).reshape(2)}
        for name in ("t_on", "t_off", "duration", "s"):
            if self.p[name] is not None:
                out[name] = np.atleast_1d(self.p[name]).astype(float)
        return out

    def time_events(self) -> list[float]:
        return getattr(self, f"events_{self.p['profile']}", self._window_events)()

    # -- the contact point -------------------------------------------------------------------
    def point(self, q, p):
        """Position and Jacobian of the contact point."""
        s = p["s"] if "s" in p else p["theta"][self.link - 1]
        position = self.model.point_function(self.link, "position")(q, p["theta"], s)
        return position, self.model.point_function(self.link, "jacobian")(q, p["theta"], s)

    def output(self, t, x, z, u, p):
        position, J = self.point(u["q"], p)
        force = getattr(self, f"force_{self.p['profile']}")(t, position,
                                                            ca.mtimes(J, u["qdot"]), p)
        return {"tau_ext": ca.mtimes(J.T, force), "F": force}

    # -- profiles ------------------------------------------------------------------------------
    def _window(self, t, p):
        on = t >= p["t_on"]
        return ca.logic_and(on, t < p["t_off"]) if "t_off" in p else on

    def _window_events(self) -> list[float]:
        return [float(self.p[k]) for k in ("t_on", "t_off") if self.p[k] is not None]

    def force_step(self, t, x_c, v_c, p):
        return ca.if_else(self._window(t, p), p["F"], ca.DM.zeros(2))

    force_pulse = force_step

    def force_ramp(self, t, x_c, v_c, p):
        rise = ca.fmin(1, ca.fmax(0, (t - p["t_on"]) / p["duration"]))
        return ca.if_else(self._window(t, p), rise * p["F"], ca.DM.zeros(2))

    def events_ramp(self) -> list[float]:
        end = float(self.p["t_on"]) + float(self.p["duration"])
        return sorted({*self._window_events(), end})
