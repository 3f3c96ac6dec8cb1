"""``hrisim reproduce``: every scenario of the report's section 3, its figures and an index.

Each report figure is one run of a shipped diagram and variant. The page lists the figure,
its parameters and figures of merit, and says where the simulation disagrees with what the
report states rather than hiding it.
"""

from __future__ import annotations

import html
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .analysis import metrics

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"


@dataclass
class Figure:
    """One report figure: which run, and what to draw."""

    number: str
    title: str
    diagram: str
    variant: str | None
    kind: str  # joint, cartesian, nullspace, observer, reaction
    report_says: str = ""
    runs: list = field(default_factory=list)


FIGURES = [
    Figure("3", "Joint angles without controller", "free_fall", None, "joint",
           "the arm falls and settles hanging down after some oscillations"),
    Figure("3b", "Free fall without friction", "free_fall", "frictionless", "joint",
           "(not in the report) energy is conserved, the arm keeps swinging"),
    Figure("4", "Gravity compensation", "gravity_compensation", None, "joint",
           "the arm stays in its initial configuration"),
    Figure("5", "PD, Kp = 25, Kd = 5", "joint_pd", "underdamped", "joint",
           "underdamped: oscillations around the desired configuration"),
    Figure("6", "PD, Kp = 5, Kd = 15", "joint_pd", "overdamped", "joint",
           "overdamped: slow approach"),
    Figure("7", "PD, Kp = 18, Kd = 12 (eq. 28)", "joint_pd", "tuned", "joint",
           "fast and well damped"),
    Figure("7b", "PD tuned, gravity compensation off", "joint_pd", "no_gravity", "joint",
           "the controller cannot bring the arm to the desired position"),
    Figure("8", "PD with damping ratio 3 (eq. 29)", "joint_pd_zeta", "zeta3", "joint",
           "overdamped"),
    Figure("9", "PD with damping ratio 1 (eq. 30)", "joint_pd_zeta", "zeta1", "joint",
           "critically damped"),
    Figure("10", "PD with damping ratio 0.3 (eq. 31)", "joint_pd_zeta", "zeta03", "joint",
           "underdamped"),
    Figure("11", "Impedance K = 15, D = 2", "cartesian_impedance", "stiff", "cartesian",
           "the TCP oscillates a lot around the target"),
    Figure("12", "Impedance K = 5, D = 10", "cartesian_impedance", "damped", "cartesian",
           "slow approach to the target"),
    Figure("13", "Impedance K = 14, D = 13 (eq. 32)", "cartesian_impedance", "tuned",
           "cartesian", "fast, damped, small overshoot"),
    Figure("13b", "Impedance, target [0, 1.5] outside the workspace", "cartesian_impedance",
           "unreachable", "cartesian", "the TCP ends at [0, 1], arm stretched and singular"),
    Figure("14", "Nullspace damping without singularity avoidance", "nullspace",
           "no_avoidance", "nullspace", "target reached, but m_kin is practically 0"),
    Figure("15", "Nullspace with singularity avoidance, alpha = 0.08", "nullspace",
           "avoidance", "nullspace",
           "the arm moves away from the singularity when m_kin goes below 0.08 and reaches "
           "the target fast"),
    Figure("16", "Collision detection", "collision", "clean", "observer",
           "the estimator detects the collision at 1 s"),
    Figure("17", "Collision detection with noise, K_I = 100", "collision", "noise_KI100",
           "observer", "fast but noisy"),
    Figure("18", "Collision detection with noise, K_I = 10", "collision", "noise_KI10",
           "observer", "best compromise"),
    Figure("19", "Collision detection with noise, K_I = 1", "collision", "noise_KI1",
           "observer", "smooth but slow"),
    Figure("19b", "Observer without the friction model", "collision", "unmodelled_friction",
           "observer", "(not in the report) the residual is large before any contact"),
]
REACTIONS = ("none", "stop", "gravity", "reflex", "retract")


def _torque_signal(d) -> str:
    """The signal that drives the plant's torque input."""
    drivers = d.graph.drivers[("robot", "tau")]
    block, port, _ = drivers[0]
    return f"{block}.{port}"


def _log(d, names) -> list[str]:
    out = []
    for name in names:
        try:
            d.resolve_signal(name)
            out.append(name)
        except KeyError:
            continue
    return out


def merits(fig: Figure, d, res) -> dict:
    """Figures of merit of one run."""
    t = res.time
    out: dict = {}
    if fig.kind == "joint":
        q = res["robot.q"]
        q_des = np.asarray(d.blocks["pd"].p["q_des"]) if "pd" in d.blocks and \
            "pd" not in d.disabled else None
        if q_des is not None:
            out["overshoot_%"] = metrics.overshoot_along_initial_error(q, q_des)
            out["settling_2%_s"] = metrics.settling_time(t, q, q_des)
            out["final_error_deg"] = float(np.degrees(metrics.final_error(q, q_des, np.inf)))
        out["final_q_deg"] = np.degrees(q[-1]).round(2).tolist()
    if fig.kind in ("cartesian", "nullspace", "observer"):
        x = res["robot.x"]
        x_des = np.asarray(d.blocks["impedance"].p["x_des"]).reshape(-1)
        if fig.kind != "observer":
            out["overshoot_%"] = metrics.overshoot_along_initial_error(x, x_des)
            axis_overshoot = metrics.overshoot_per_axis(x, x_des)[0]
            out["axis_overshoot_mm"] = (1e3 * np.asarray(axis_overshoot)).round(1).tolist()
            out["settling_2%_s"] = metrics.settling_time(t, x, x_des)
        out["final_x_m"] = x[-1].round(4).tolist()
        out["final_error_mm"] = float(1e3 * metrics.final_error(x, x_des))
    if fig.kind in ("cartesian", "nullspace"):
        m_kin = res["robot.m_kin"][:, 0]
        out["initial_m_kin"] = float(m_kin[0])
        out["min_m_kin"] = metrics.minimum(m_kin)
        out["final_m_kin"] = float(m_kin[-1])
    if fig.kind == "nullspace":
        alpha = float(np.asarray(d.blocks["nullspace"].p["alpha"]))
        above = np.nonzero(m_kin > alpha)[0]
        if above.size:  # the lowest point once the arm has first left the region m_kin <= alpha
            k = int(np.argmin(m_kin[above[0]:])) + above[0]
            out["min_m_kin_after_leaving_alpha"] = float(m_kin[k])
            out["time_of_that_minimum_s"] = float(t[k])
    if fig.kind == "observer":
        out.update(_observer_merits(d, res))
    return {k: v for k, v in out.items() if v is not None}


def _observer_merits(d, res) -> dict:
    t, r, true = res.time, res["observer.r"], res["contact.tau_ext"]
    t_on = float(np.asarray(d.blocks["contact"].p["t_on"]))
    before = t < t_on
    threshold = 0.5 * np.max(np.abs(true[-1]))
    found = metrics.detection(t, r, threshold, t_on)
    return {
        "threshold_Nm": float(threshold),
        "residual_std_before_contact_Nm": np.std(r[before & (t > 0.1)], axis=0).round(4).tolist(),
        "max_residual_before_contact_Nm": float(np.max(np.abs(r[before]))),
        "detection_delay_s": found.delay,
        "false_alarms": found.false_alarms,
    }


def _draw(fig: Figure, d, res, out_dir: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = res.time
    name = f"fig{fig.number}.png"
    if fig.kind == "joint":
        f, axes = plt.subplots(1, 2, figsize=(10, 3.4), dpi=100)
        axes[0].plot(t, np.degrees(res["robot.q"]))
        axes[0].set_ylabel("joint angle (deg)")
        axes[0].legend(["q1", "q2", "q3"], fontsize=7)
        axes[1].plot(t, res[_torque_signal(d)])
        axes[1].set_ylabel("joint torque (N m)")
    elif fig.kind in ("cartesian", "nullspace"):
        f, axes = plt.subplots(1, 2, figsize=(10, 3.4), dpi=100)
        x_des = np.asarray(d.blocks["impedance"].p["x_des"]).reshape(-1)
        axes[0].plot(t, res["robot.x"])
        for value in x_des:
            axes[0].axhline(value, ls="--", lw=0.8, color="k")
        axes[0].set_ylabel("TCP position (m)")
        axes[0].legend(["x", "y", "target"], fontsize=7)
        axes[1].plot(t, res["robot.m_kin"])
        if fig.kind == "nullspace":
            alpha = float(np.asarray(d.blocks["nullspace"].p["alpha"]))
            axes[1].axhline(alpha, ls="--", color="r", lw=0.8, label=f"alpha = {alpha:g}")
            axes[1].legend(fontsize=7)
        axes[1].set_ylabel("m_kin (m^2)")
    else:
        f, axes = plt.subplots(1, 2, figsize=(10, 3.4), dpi=100)
        axes[0].plot(t, res["robot.x"])
        axes[0].set_ylabel("TCP position (m)")
        axes[1].plot(t, res["observer.r"], lw=0.8)
        axes[1].plot(t, res["contact.tau_ext"], "k--", lw=0.8)
        t_on = float(np.asarray(d.blocks["contact"].p["t_on"]))
        axes[1].axvline(t_on, color="r", lw=0.6)
        axes[1].set_ylabel("estimated (solid) / true (dashed) tau_ext (N m)")
    for ax in axes:
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    f.suptitle(f"Figure {fig.number}: {fig.title}", fontsize=10)
    f.tight_layout()
    f.savefig(out_dir / name)
    plt.close(f)
    return name


def _observations(fig: Figure, m: dict) -> list[str]:
    """What the run shows next to what the report says, including disagreements."""
    notes = []
    if fig.kind == "nullspace":
        notes.append(f"m_kin starts at {m['initial_m_kin']:.4f} (q_i itself), reaches a minimum "
                     f"of {m['min_m_kin']:.2e} and ends at {m['final_m_kin']:.4f}")
        low = m.get("min_m_kin_after_leaving_alpha")
        if fig.number == "15" and low is not None and low <= 0.08:
            notes.append(f"the report says the arm moves away once m_kin goes below 0.08; here "
                         f"q_i already starts inside that region, and after leaving it m_kin "
                         f"dips back to {low:.4f} at t = {m['time_of_that_minimum_s']:.2f} s "
                         "before settling above alpha: the arm does not stay clear of alpha")
    if fig.kind == "cartesian" and "axis_overshoot_mm" in m:
        notes.append(f"the TCP passes the target by {m['axis_overshoot_mm']} mm in x and y "
                     f"({m['overshoot_%']:.1f} % along the initial error)")
    if fig.kind == "observer" and "residual_std_before_contact_Nm" in m:
        delay = m.get("detection_delay_s")
        seen = f"after {1e3 * delay:.0f} ms" if delay is not None else "never"
        notes.append(f"residual std before contact: {m['residual_std_before_contact_Nm']} N m; "
                     f"with a threshold of {m['threshold_Nm']:.2f} N m (half the contact "
                     f"torque) the contact is seen {seen} with {m['false_alarms']} false "
                     "alarm(s) before it")
    return notes


def reproduce(out_dir: str | Path, diagrams: Path = DIAGRAMS, progress=None) -> dict:
    """Run every figure's scenario and write ``out_dir/index.html`` with the figures."""
    from hrisim.core.diagram import load
    from hrisim.core.results import atomic_directory

    summary: dict = {"figures": [], "reactions": None}
    started = time.perf_counter()
    with atomic_directory(out_dir) as tmp:
        for fig in FIGURES:
            d = load(diagrams / f"{fig.diagram}.yaml", fig.variant)
            names = ["robot.q", "robot.x", "robot.m_kin", "observer.r", "contact.tau_ext",
                     _torque_signal(d)]
            t0 = time.perf_counter()
            res = d.simulate(log=_log(d, names), progress=progress)
            m = merits(fig, d, res)
            image = _draw(fig, d, res, tmp)
            overrides = (d.loaded.data.get("variants") or {}).get(fig.variant) or {}
            summary["figures"].append({
                "figure": fig.number, "title": fig.title, "diagram": f"{fig.diagram}.yaml",
                "variant": fig.variant, "parameters": {k: str(v) for k, v in overrides.items()},
                "report_says": fig.report_says, "merits": m, "image": image,
                "observations": _observations(fig, m), "method": res.method,
                "run_time_s": round(time.perf_counter() - t0, 3)})
        reaction_file = diagrams / "collision_reaction.yaml"
        if reaction_file.exists():
            summary["reactions"] = _reactions(load, reaction_file, tmp, progress)
        summary["total_time_s"] = round(time.perf_counter() - started, 2)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2))
        (tmp / "index.html").write_text(_page(summary))
    return summary


def _reactions(load, path: Path, out_dir: Path, progress) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f, ax = plt.subplots(figsize=(8, 3.6), dpi=100)
    rows = []
    for strategy in REACTIONS:
        d = load(path, strategy)
        res = d.simulate(log=_log(d, ["contact.F", "monitor.t_detect", "robot.x"]),
                         progress=progress)
        force = np.linalg.norm(res["contact.F"], axis=1)
        t = res.time
        touching = force > metrics.FLOOR
        first = t[np.argmax(touching)] if touching.any() else None
        t_detect = float(res["monitor.t_detect"][-1, 0]) if "monitor.t_detect" in res else -1
        rows.append({
            "strategy": strategy,
            "peak_force_N": metrics.peak_norm(res["contact.F"]),
            "final_force_N": float(force[-1]),
            "contact_duration_s": metrics.time_above(t, res["contact.F"]),
            "detection_after_contact_s": (t_detect - first) if first is not None and
            t_detect >= 0 else None})
        ax.plot(t, force, label=strategy)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("contact force |F| (N)")
    ax.set_title("Collision reaction strategies against a wall")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    f.tight_layout()
    f.savefig(out_dir / "reactions.png")
    plt.close(f)
    return {"image": "reactions.png", "rows": rows}


def _page(summary: dict) -> str:
    esc = html.escape
    parts = ["<!doctype html><meta charset='utf-8'><title>hrisim: report scenarios</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 6px;"
             "font-size:13px}img{max-width:100%}</style>",
             "<h1>Programming and control for human robot interaction: section 3</h1>",
             f"<p>{len(summary['figures'])} runs in {summary['total_time_s']} s.</p>",
             "<h2>Figures of merit</h2><table><tr><th>figure</th><th>diagram</th>"
             "<th>variant</th><th>figures of merit</th></tr>"]
    for row in summary["figures"]:
        merit = "<br>".join(f"{esc(k)} = {esc(str(v))}" for k, v in row["merits"].items())
        parts.append(f"<tr><td><a href='#fig{row['figure']}'>{row['figure']}</a></td>"
                     f"<td>{esc(row['diagram'])}</td><td>{esc(str(row['variant']))}</td>"
                     f"<td>{merit}</td></tr>")
    parts.append("</table>")
    for row in summary["figures"]:
        params = ", ".join(f"{esc(k)}: {esc(v)}" for k, v in row["parameters"].items())
        notes = "".join(f"<li>{esc(n)}</li>" for n in row["observations"])
        parts.append(f"<h2 id='fig{row['figure']}'>Figure {row['figure']}: {esc(row['title'])}"
                     f"</h2><p><code>hrisim run diagrams/{esc(row['diagram'])}"
                     f"{' --variant ' + esc(row['variant']) if row['variant'] else ''}</code>"
                     f" ({esc(row['method'])}, {row['run_time_s']} s)<br>parameters: "
                     f"{params or 'as in the file'}<br>the report says: "
                     f"{esc(row['report_says'])}</p><ul>{notes}</ul>"
                     f"<img src='{row['image']}'>")
    reactions = summary.get("reactions")
    if reactions:
        parts.append("<h2>Collision reactions (report 2.7.6)</h2><table><tr>" + "".join(
            f"<th>{esc(k)}</th>" for k in reactions["rows"][0]) + "</tr>")
        for row in reactions["rows"]:
            parts.append("<tr>" + "".join(
                f"<td>{esc(f'{v:.4g}' if isinstance(v, float) else str(v))}</td>"
                for v in row.values()) + "</tr>")
        parts.append(f"</table><img src='{reactions['image']}'>")
    return "\n".join(parts)
