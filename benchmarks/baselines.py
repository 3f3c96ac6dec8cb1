"""Hand-written closed loops of the PD-controlled arm, the references hrisim is measured against.

(a) a numpy right-hand side (link Jacobians, written out) integrated by scipy's ``solve_ivp``;
(b) the closed loop as one CasADi function, integrated inside CasADi by CVODES or by
    fixed-step RK4 repeated with ``mapaccum``.
Both compute tau = g(q) + Kp (q_des - q) - Kd qdot and qddot = M^-1 (tau - f qdot - C qdot - g).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp


def numpy_arm(lengths, masses, com, inertias, gravity):
    """M(q), the velocity-product torque C(q, qd) qd and g(q) of a planar arm, in numpy."""
    n = len(lengths)

    def terms(q, qd):
        phi, phid = np.cumsum(q), np.cumsum(qd)
        u = np.stack([np.cos(phi), np.sin(phi)], axis=1)
        perp = np.stack([-np.sin(phi), np.cos(phi)], axis=1)
        M = np.zeros((n, n))
        h = np.zeros(n)
        g = np.zeros(n)
        for i in range(n):
            reach = np.append(lengths[:i], com[i])       # segment lengths up to COM i
            Jv = np.zeros((2, n))
            for j in range(i + 1):
                Jv[:, j] = (reach[j:, None] * perp[j:i + 1]).sum(axis=0)
            Jw = np.zeros(n)
            Jw[: i + 1] = 1.0
            acc = -(reach[:, None] * phid[: i + 1, None] ** 2 * u[: i + 1]).sum(axis=0)
            M += masses[i] * Jv.T @ Jv + inertias[i] * np.outer(Jw, Jw)
            h += masses[i] * Jv.T @ acc
            g += masses[i] * gravity * Jv[1]
        return M, h, g

    return terms


def numpy_pd_rhs(arm, Kp, Kd, q_des, friction):
    """x' = f(x) of the PD + gravity compensation loop, x = [q; qdot]."""
    n = len(q_des)

    def rhs(t, x):
        q, qd = x[:n], x[n:]
        M, h, g = arm(q, qd)
        tau = g + Kp @ (q_des - q) - Kd @ qd
        return np.concatenate([qd, np.linalg.solve(M, tau - friction * qd - h - g)])

    return rhs


def scipy_run(rhs, x0, t_end, grid, rtol, atol):
    sol = solve_ivp(rhs, (0, t_end), x0, method="RK45", t_eval=grid, rtol=rtol, atol=atol)
    return sol.y.T


def casadi_pd_ode(model, Kp, Kd, q_des, friction):
    """The closed loop as one CasADi function (x) -> x', using the arm model's functions."""
    n = model.n
    x = ca.SX.sym("x", 2 * n)
    q, qd = x[:n], x[n:]
    theta = ca.DM(model.theta)
    g = model.function("g")(q, theta)
    tau = g + ca.mtimes(ca.DM(Kp), ca.DM(q_des) - q) - ca.mtimes(ca.DM(Kd), qd)
    qdd = model.function("fd")(q, qd, tau - friction * qd, theta)
    return x, ca.vertcat(qd, qdd)


def casadi_cvodes_runner(x, xdot, grid, rtol, atol):
    """CVODES over the whole grid, built once: ``run(x0) -> states (len(grid) x nx)``."""
    F = ca.integrator("F", "cvodes", {"x": x, "ode": xdot}, 0.0, list(grid[1:]),
                      {"abstol": atol, "reltol": rtol})
    return lambda x0: np.vstack([x0, np.asarray(F(x0=x0)["xf"]).T])


def casadi_rk4_runner(x, xdot, h, steps):
    """Fixed-step RK4 repeated with ``mapaccum``, built once: ``run(x0) -> states``."""
    f = ca.Function("f", [x], [xdot])
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    step = ca.Function("step", [x], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    run = step.mapaccum("run", steps)
    return lambda x0: np.vstack([x0, np.asarray(run(x0)).T])


def casadi_collision_runner(model, K, D, x_des, friction, K_I, F, t_on, noise, h, steps):
    """The collision scenario written by hand as one CasADi step repeated with ``mapaccum``.

    State [q; qdot; p_hat]: impedance + gravity compensation on the clean state, a step force
    F at the TCP from t_on, and the momentum observer on q + n_q, qdot + n_qd with the
    noise sample of each step given as a table (one column per step).
    Returns ``run(x0) -> q`` on the step grid.
    """
    n = model.n
    theta = ca.DM(model.theta)
    fn = {name: model.function(name) for name in ("fk", "J", "g", "M", "CTqdot", "fd")}
    x, t, w = ca.SX.sym("x", 3 * n), ca.SX.sym("t"), ca.SX.sym("w", 2 * n)

    def rhs(time, state):
        q, qd, p_hat = state[:n], state[n:2 * n], state[2 * n:]
        J = fn["J"](q, theta)
        xdot = ca.mtimes(J, qd)
        tau = fn["g"](q, theta) + ca.mtimes(J.T, ca.mtimes(ca.DM(K), ca.DM(x_des) -
                                                            fn["fk"](q, theta))
                                            - ca.mtimes(ca.DM(D), xdot))
        tau_ext = ca.if_else(time >= t_on, ca.mtimes(J.T, ca.DM(F)), ca.DM.zeros(n))
        qdd = fn["fd"](q, qd, tau + tau_ext - friction * qd, theta)
        qm, qdm = q + w[:n], qd + w[n:]
        r = K_I * (ca.mtimes(fn["M"](qm, theta), qdm) - p_hat)
        p_dot = tau - friction * qdm + fn["CTqdot"](qm, qdm, theta) - fn["g"](qm, theta) + r
        return ca.vertcat(qd, qdd, p_dot)

    k1 = rhs(t, x)
    k2 = rhs(t + h / 2, x + h / 2 * k1)
    k3 = rhs(t + h / 2, x + h / 2 * k2)
    k4 = rhs(t + h * (1 - 1e-9), x + h * k3)  # a step starting at t_on acts from t_on on
    step = ca.Function("step", [x, t, w], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    run = step.mapaccum("run", steps)
    times = np.arange(steps)[None, :] * h

    def simulate(x0):
        states = np.asarray(run(x0, times, noise[:steps].T))
        return np.vstack([x0[:n], states[:n].T])

    return simulate
