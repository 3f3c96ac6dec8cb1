"""Controllers of the report: gravity compensation, joint PD, Cartesian impedance, nullspace.

References (``q_des`` of JointPD, ``x_des`` of CartesianImpedance) are the sum of a tunable
parameter and an input that reads 0 when nothing drives it: unconnected, the parameter is
the reference; driven by a trajectory, leave the parameter at its default 0 and the input
is the reference. (An input default is compiled in as a constant; a parameter stays tunable,
so variants and events can move the target without recompiling.)
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
from hrisim.analysis.damping import design_damping
from hrisim.analysis.impedance import as_cartesian_gain

from hrisim.core.block import Param, ParamError, Port
from hrisim.core.registry import register

from .common import MODEL, RobotBlock, pseudo_inverse_transpose


@register
class GravityCompensation(RobotBlock):
    """Gravity compensation.

    Inputs: ``q`` (rad).  Outputs: ``tau`` (N m), feeds through from q.
    Equation: tau = g(q), the gravity torque of the robot model.
    """

    type_name = "GravityCompensation"
    summary = "gravity compensation tau = g(q)"
    params = {"model": MODEL}

    def declare(self):
        self.load_model()
        self.d.inputs = {"q": Port(self.n, "rad")}
        self.d.outputs = {"tau": Port(self.n, "N*m")}
        self.d.feedthrough = {"tau": ("q",)}

    def tunables(self):
        return self.model_tunables()

    def output(self, t, x, z, u, p):
        return {"tau": self.f("g", u["q"], p=p)}


@register
class JointPD(RobotBlock):
    """Joint PD controller (report eq. 1), with an optional modal damping design (eq. 6).

    Inputs: ``q`` (rad), ``qdot`` (rad/s), ``q_des`` (rad, default 0: added to the parameter
    ``q_des``), ``qdot_des`` (rad/s, default 0), ``tau_ff`` (N m, default 0: feed-forward).
    Outputs: ``tau`` (N m), feeds through from every input.

    Equation: tau = Kp (q_d - q) + Kd (qdot_des - qdot) + tau_ff, q_d = q_des (parameter) +
    q_des (input). Left unwired, qdot_des and tau_ff read 0 and the law is the report's
    regulator tau = Kp (q_d - q) - Kd qdot; wired to a trajectory, the same Kd (given or
    designed from zeta) damps the tracking error.
    Kp and Kd are a scalar (k I), a vector (diagonal) or an n x n matrix. With ``zeta`` the
    damping is designed instead of given, at the configuration ``q_design`` (default: where
    the arm starts, the value of the input q at t = 0, i.e. the plant's q0):
    Kd = design_damping(M(q_design), Kp, zeta), which is 2 zeta sqrtm(M Kp) for a scalar Kp
    (eq. 6) and gives every mode of M e'' + Kd e' + Kp e = 0 the ratio zeta for any Kp.
    """

    type_name = "JointPD"
    summary = ("joint PD tau = Kp (q_des - q) + Kd (qdot_des - qdot) + tau_ff (Kd given or "
               "designed from zeta)")
    params = {
        "model": MODEL,
        "Kp": Param(doc="stiffness: scalar, per joint, or n x n matrix", unit="N*m/rad"),
        "Kd": Param(None, "damping: scalar, per joint, or n x n matrix (or give zeta)",
                    "N*m*s/rad"),
        "q_des": Param(0.0, "desired joint angles (added to the q_des input)", "rad"),
        "zeta": Param(None, "damping ratio: design Kd from M(q_design) and Kp"),
        "q_design": Param(None, "configuration where Kd is designed (with zeta; default: "
                          "the input q at t = 0, the robot's q0)", "rad"),
    }

    def declare(self):
        self.load_model()
        n = self.n
        self.Kp = self.gain("Kp")
        self.q_des = self.per_joint("q_des")
        zeta, Kd = self.p["zeta"], self.p["Kd"]
        if (zeta is None) == (Kd is None):
            raise ParamError("Kd", "give either Kd or zeta (to design Kd)",
                             "e.g. Kd: 12, or zeta: 1")
        self.q_design = None if self.p["q_design"] is None else self.per_joint("q_design")
        if zeta is None:
            self.Kd = self.gain("Kd")
        else:
            if np.size(zeta) != 1 or float(zeta) < 0:
                raise ParamError("zeta", "zeta must be one non-negative number", "e.g. 1")
            warn_unless_spd(self, "Kp", self.Kp, "a mode without stiffness gets no damping "
                            "from the zeta design", definite=True)
            self.Kd = np.zeros((n, n))  # designed once q_design is known
            if self.q_design is not None:
                self._design(self.q_design)
            self.d.starts_from_inputs = self.q_design is None
        self.d.inputs = {"q": Port(n, "rad"), "qdot": Port(n, "rad/s"),
                         "q_des": Port(n, "rad", default=0.0,
                                       doc="reference, added to the parameter q_des"),
                         "qdot_des": Port(n, "rad/s", default=0.0, doc="velocity reference"),
                         "tau_ff": Port(n, "N*m", default=0.0, doc="feed-forward torque")}
        self.d.outputs = {"tau": Port(n, "N*m")}
        self.d.feedthrough = {"tau": ("q", "qdot", "q_des", "qdot_des", "tau_ff")}

    def _design(self, q_design: np.ndarray) -> None:
        try:
            self.Kd = design_damping(self.model.eval("M", q_design), self.Kp,
                                     float(self.p["zeta"]))
        except ValueError as exc:
            raise ParamError("Kp", str(exc), "give a symmetric positive definite Kp") from exc
        self.q_design = np.asarray(q_design, dtype=float)

    def start_from(self, u0):
        self._design(u0["q"])

    def tunables(self):
        return {**self.model_tunables(), "Kp": self.Kp, "Kd": self.Kd, "q_des": self.q_des}

    def output(self, t, x, z, u, p):
        error = p["q_des"] + u["q_des"] - u["q"]
        rate_error = u["qdot_des"] - u["qdot"]
        return {"tau": ca.mtimes(p["Kp"], error) + ca.mtimes(p["Kd"], rate_error) + u["tau_ff"]}


def warn_unless_spd(block: RobotBlock, name: str, gain: np.ndarray, consequence: str,
                    definite: bool = False) -> None:
    """Warn when ``gain`` is not symmetric positive semi-definite (``definite``: definite)."""
    scale = max(float(np.abs(gain).max()), np.finfo(float).tiny)
    symmetric = np.allclose(gain, gain.T, rtol=0.0, atol=1e-10 * scale)
    lowest = float(np.linalg.eigvalsh(0.5 * (gain + gain.T)).min())
    if not symmetric:
        problem = "is not symmetric"
    elif lowest < -1e-10 * scale:
        problem = f"has a negative eigenvalue ({lowest:.3g})"
    elif definite and lowest <= 1e-10 * scale:
        problem = "is singular (an eigenvalue is 0)"
    else:
        return
    warnings.warn(f"{block.name}.{name} {problem}: {consequence}", stacklevel=2)


def cartesian_gain(block: RobotBlock, name: str) -> np.ndarray:
    try:
        return as_cartesian_gain(block.p[name])
    except ValueError as exc:
        raise ParamError(name, str(exc), f"give {name} as a scalar, 2 values, a 2x2 matrix or "
                         "the report's 3x3 form with a zero third row and column") from exc


@register
class CartesianImpedance(RobotBlock):
    """Translational Cartesian impedance controller (report eq. 12).

    Inputs: ``q`` (rad), ``qdot`` (rad/s), ``x_des`` (m, default 0: added to the parameter
    ``x_des``).  Outputs: ``tau`` (N m), feeds through from q, qdot and x_des.

    Equation: tau = J(q)^T (K (x_d - x) - D xdot), x = fk(q), xdot = J(q) qdot,
    x_d = x_des (parameter) + x_des (input). The spring pulls the TCP towards x_d (the
    report writes x~ = x - x_d in eq. 10 but its results pull towards the target). K and D
    are a scalar, 2 values (diagonal), a 2 x 2 matrix or the report's 3 x 3 form whose zero
    rotational row and column are dropped.
    """

    type_name = "CartesianImpedance"
    summary = "Cartesian impedance tau = J^T (K (x_des - x) - D xdot)"
    params = {
        "model": MODEL,
        "K": Param(doc="translational stiffness (scalar, 2 values, 2x2 or 3x3)", unit="N/m"),
        "D": Param(doc="translational damping (scalar, 2 values, 2x2 or 3x3)", unit="N*s/m"),
        "x_des": Param(0.0, "desired TCP position [x, y] (added to the x_des input)", "m"),
    }

    def declare(self):
        self.load_model()
        self.K, self.D = cartesian_gain(self, "K"), cartesian_gain(self, "D")
        for name, gain in (("K", self.K), ("D", self.D)):
            warn_unless_spd(self, name, gain, "the impedance is then not a passive spring and "
                            "damper")
        self.x_des = self.per_joint("x_des", 2)
        self.d.inputs = {"q": Port(self.n, "rad"), "qdot": Port(self.n, "rad/s"),
                         "x_des": Port(2, "m", default=0.0,
                                       doc="reference, added to the parameter x_des")}
        self.d.outputs = {"tau": Port(self.n, "N*m")}
        self.d.feedthrough = {"tau": ("q", "qdot", "x_des")}

    def tunables(self):
        return {**self.model_tunables(), "K": self.K, "D": self.D, "x_des": self.x_des}

    def output(self, t, x, z, u, p):
        J = self.f("J", u["q"], p=p)
        error = p["x_des"] + u["x_des"] - self.f("fk", u["q"], p=p)
        force = ca.mtimes(p["K"], error) - ca.mtimes(p["D"], ca.mtimes(J, u["qdot"]))
        return {"tau": ca.mtimes(J.T, force)}


@register
class Nullspace(RobotBlock):
    """Nullspace torque of the redundant arm (report eqs. 14-21).

    Inputs: ``q`` (rad), ``qdot`` (rad/s).  Outputs: ``tau`` (N m), feeds through from q
    and qdot.

    Equation, with J the 2 x n TCP Jacobian and J^+ = J^T (J J^T)^-1 (eq. 15)::

        tau    = (I - J^T J^{+T}) (tau_0 + tau_n2)                  (eqs. 14, 21)
        tau_0  = D qdot                                             (eq. 17; D < 0 damps)
        tau_n2 = -k_s m_kin (m_kin - alpha) cot(q_2) e_2  if m_kin <= alpha, else 0  (eq. 20)

    with m_kin = l1 l2 |sin q_2| (eq. 18) and e_2 the second joint; tau_n2 only with
    ``avoid_singularity``. The projection leaves the TCP force unchanged: J^{+T} tau = 0.
    """

    type_name = "Nullspace"
    summary = "nullspace torque (I - J^T J^+T)(D qdot + singularity avoidance)"
    params = {
        "model": MODEL,
        "D": Param(doc="nullspace gain tau_0 = D qdot (scalar, per joint, or matrix; the "
                   "report's D = -6 damps)", unit="N*m*s/rad"),
        "avoid_singularity": Param(False, "add the singularity-avoidance torque (eq. 20)",
                                   kind="flag"),
        "k_s": Param(10000.0, "gain of the singularity potential (eq. 19)"),
        "alpha": Param(0.08, "m_kin below which the avoidance acts", "m^2"),
    }

    def declare(self):
        self.load_model()
        if self.n < 2:
            raise ParamError("model", "the singularity avoidance needs at least 2 links")
        self.D = self.gain("D")
        for name in ("k_s", "alpha"):
            if np.size(self.p[name]) != 1:
                raise ParamError(name, f"{name} must be one number", "e.g. k_s: 10000")
        self.d.inputs = {"q": Port(self.n, "rad"), "qdot": Port(self.n, "rad/s")}
        self.d.outputs = {"tau": Port(self.n, "N*m")}
        self.d.feedthrough = {"tau": ("q", "qdot")}

    def tunables(self):
        out = {**self.model_tunables(), "D": self.D}
        if self.p["avoid_singularity"]:
            out.update(k_s=np.atleast_1d(self.p["k_s"]), alpha=np.atleast_1d(self.p["alpha"]))
        return out

    def output(self, t, x, z, u, p):
        q, qdot = u["q"], u["qdot"]
        J = self.f("J", q, p=p)
        projector = ca.SX.eye(self.n) - ca.mtimes(J.T, pseudo_inverse_transpose(J))
        torque = ca.mtimes(p["D"], qdot)
        if self.p["avoid_singularity"]:
            m_kin = self.f("m_kin", q, p=p)
            push = -p["k_s"] * m_kin * (m_kin - p["alpha"]) * ca.cos(q[1]) / ca.sin(q[1])
            avoid = ca.if_else(m_kin <= p["alpha"], push, 0)
            torque = torque + ca.vertcat(0, avoid, ca.SX(self.n - 2, 1))
        return {"tau": ca.mtimes(projector, torque)}
