"""The pictures of ``hrisim reproduce``: one PNG per report figure, two panels each.

Every panel has a legend naming its curves (q1..q3, x/y, estimated against true), event
lines carry a label, the layout is constrained so labels do not run into each other, and a
panel whose every curve is zero (the torque of an arm without controller) is replaced by one
that says something (its joint velocities).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.outputs import save_figure

JOINTS = ("q1", "q2", "q3", "q4", "q5", "q6", "q7")
HANGING = np.array([-np.pi / 2, 0.0, 0.0])  # the arm hanging straight down, at rest
COLORS = ("C0", "C1", "C2", "C3", "C4", "C5", "C6")


def signal_into(d, block: str, port: str) -> str:
    """The signal that drives the input ``block.port``."""
    source, output, _ = d.graph.drivers[(block, port)][0]
    return f"{source}.{output}"


def torque_signal(d) -> str:
    """The signal that drives the plant's torque input."""
    return signal_into(d, "robot", "tau")


def _per_joint(ax, t, y, symbol: str, style: str = "-", suffix: str = "", lw: float = 1.2):
    for k in range(y.shape[1]):
        ax.plot(t, y[:, k], style, color=COLORS[k], lw=lw,
                label=f"{symbol}{k + 1}{suffix}")


def _joint_panels(fig, d, res, axes) -> None:
    t = res.time
    _per_joint(axes[0], t, np.degrees(res["robot.q"]), "q")
    if fig.kind in ("joint", "fall"):
        target = HANGING if fig.kind == "fall" else np.asarray(d.blocks["pd"].p["q_des"])
        for k, value in enumerate(np.degrees(target)):
            axes[0].axhline(value, ls=":", lw=0.8, color=COLORS[k],
                            label=f"{'hanging' if fig.kind == 'fall' else 'q_des'}{k + 1}")
    axes[0].set_ylabel("joint angle (deg)")
    tau = res[torque_signal(d)]
    if np.any(tau != 0) or "robot.qdot" not in res:
        _per_joint(axes[1], t, tau, "tau")
        axes[1].set_ylabel("joint torque (N*m)")
    else:  # no controller: the torque is zero, the velocities say how the arm swings
        _per_joint(axes[1], t, np.degrees(res["robot.qdot"]), "qdot")
        axes[1].set_ylabel("joint velocity (deg/s), no torque applied")


def _cartesian_panels(fig, d, res, axes) -> None:
    t = res.time
    x_des = np.asarray(d.blocks["impedance"].p["x_des"]).reshape(-1)
    for k, name in enumerate("xy"):
        axes[0].plot(t, res["robot.x"][:, k], color=COLORS[k], label=name)
        axes[0].axhline(x_des[k], ls="--", lw=0.8, color=COLORS[k], label=f"{name} target")
    axes[0].set_ylabel("TCP position (m)")
    axes[1].plot(t, res["robot.m_kin"][:, 0], color="C4", label="m_kin")
    if fig.kind == "nullspace":
        alpha = float(np.asarray(d.blocks["nullspace"].p["alpha"]))
        axes[1].axhline(alpha, ls="--", color="r", lw=0.8, label=f"alpha = {alpha:g}")
    axes[1].set_ylabel("manipulability m_kin (m^2)")


def _observer_panels(fig, d, res, axes) -> None:
    t = res.time
    t_on = float(np.asarray(d.blocks["contact"].p["t_on"]))
    for k, name in enumerate("xy"):
        axes[0].plot(t, res["robot.x"][:, k], color=COLORS[k], label=name)
    axes[0].set_ylabel("TCP position (m)")
    _per_joint(axes[1], t, res["observer.r"], "r", suffix=" estimated", lw=0.8)
    _per_joint(axes[1], t, res["contact.tau_ext"], "tau_ext", style="--", suffix=" true",
               lw=1.0)
    threshold = 0.5 * np.max(np.abs(res["contact.tau_ext"][-1]))
    axes[1].axhline(threshold, color="0.4", ls=":", lw=0.8, label="detection threshold")
    axes[1].axhline(-threshold, color="0.4", ls=":", lw=0.8)
    axes[1].set_ylabel("external torque (N*m)")
    for ax in axes:
        ax.axvline(t_on, color="r", lw=0.8, label=f"contact at {t_on:g} s")


def draw_figure(fig, d, res, out_dir: Path) -> str:
    """Draw report figure ``fig`` from run ``res`` of diagram ``d`` into ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f, axes = plt.subplots(1, 2, figsize=(11, 3.8), dpi=100, layout="constrained")
    if fig.kind in ("fall", "hold", "joint"):
        _joint_panels(fig, d, res, axes)
    elif fig.kind in ("cartesian", "nullspace"):
        _cartesian_panels(fig, d, res, axes)
    else:
        _observer_panels(fig, d, res, axes)
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best", ncol=2)
    f.suptitle(f"Figure {fig.number}: {fig.title}", fontsize=10)
    name = f"fig{fig.number}.png"
    save_figure(f, name, root=out_dir)
    plt.close(f)
    return name
