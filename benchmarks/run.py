"""Speed and scale of hrisim, as ratios against hand-written baselines run in the same process.

    python benchmarks/run.py [--quick] [--json OUT]

Every case reports the median wall time of several repeats, and its trajectory error
max |q - q_ref| against a tight-tolerance reference; a mode counts as accurate at 1e-5 rad.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import baselines  # noqa: E402
from hrisim.blocks.robot.model import arm_model, symbolic_function  # noqa: E402
from hrisim.blocks.robot.params import load_robot  # noqa: E402

from hrisim import load  # noqa: E402

ACCURATE = 1e-5
MODES = ("cvodes", "casadi-rk4", "scipy", "rk4")


def timed(fn, repeats: int):
    """Median wall time of ``fn()`` over ``repeats`` runs, and its last result."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def q_error(q, q_ref) -> float:
    return float(np.max(np.abs(np.asarray(q) - np.asarray(q_ref))))


def diagram_case(name: str, variant: str, repeats: int, reference_q=None) -> dict:
    """hrisim's time in each solver mode on one shipped diagram."""
    d = load(ROOT / "diagrams" / f"{name}.yaml", variant)
    if reference_q is None:
        ref = d.simulate(method="scipy", settings=_tight(d.settings), log=["robot.q"])
        reference_q = ref["robot.q"]
    rows = {}
    for mode in MODES:
        seconds, res = timed(lambda m=mode: d.simulate(method=m, log=["robot.q"]), repeats)
        err = q_error(res["robot.q"], reference_q)
        rows[f"hrisim {mode}"] = {"s": seconds, "error_rad": err, "accurate": err <= ACCURATE}
    return rows


def _tight(settings):
    from hrisim.core.settings import SolverSettings

    s = SolverSettings(**vars(settings))
    s.scipy_method, s.rtol, s.atol = "DOP853", 1e-12, 1e-13
    return s


def joint_pd_case(repeats: int) -> dict:
    """joint_pd --variant tuned against the numpy and CasADi closed loops."""
    d = load(ROOT / "diagrams" / "joint_pd.yaml", "tuned")
    robot, pd = d.blocks["robot"], d.blocks["pd"]
    params = load_robot(robot.p["model"], robot.base_dir)
    model = arm_model(params)
    n = params.n
    Kp = np.asarray(pd.tunables()["Kp"]) * np.ones((1, 1))
    Kd = np.asarray(pd.tunables()["Kd"]) * np.ones((1, 1))
    Kp = Kp if Kp.shape == (n, n) else float(Kp.reshape(-1)[0]) * np.eye(n)
    Kd = Kd if Kd.shape == (n, n) else float(Kd.reshape(-1)[0]) * np.eye(n)
    q_des = np.zeros(n)
    friction = float(np.asarray(robot.p["friction"]))
    x0 = np.concatenate([np.asarray(robot.p["q0"]), np.zeros(n)])
    s = d.settings
    grid = np.arange(0, round(s.t_end / s.log_step) + 1) * s.log_step
    x_sym, xdot = baselines.casadi_pd_ode(model, Kp, Kd, q_des, friction)
    reference = baselines.casadi_cvodes_run(x_sym, xdot, x0, grid, 1e-12, 1e-14)[:, :n]
    rows = diagram_case("joint_pd", "tuned", repeats, reference)
    rhs = baselines.numpy_pd_rhs(baselines.numpy_arm(params.lengths, params.masses, params.com,
                                                     params.inertias, params.gravity),
                                 Kp, Kd, q_des, friction)
    runs = {
        "numpy + solve_ivp RK45": lambda: baselines.scipy_run(rhs, x0, s.t_end, grid,
                                                              s.rtol, s.atol),
        "CasADi cvodes": lambda: baselines.casadi_cvodes_run(x_sym, xdot, x0, grid,
                                                             s.rtol, s.atol),
        "CasADi RK4 mapaccum": lambda: baselines.casadi_rk4_run(x_sym, xdot, x0, s.log_step,
                                                                len(grid) - 1),
    }
    for label, fn in runs.items():
        seconds, traj = timed(fn, 1 if "numpy" in label else repeats)
        err = q_error(traj[:, :n], reference)
        rows[label] = {"s": seconds, "error_rad": err, "accurate": err <= ACCURATE}
    return rows


def process_case() -> dict:
    """Whole-process time of a cached `hrisim run` against importing casadi, numpy, scipy."""
    cmd = [sys.executable, "-m", "hrisim.cli", "run", str(ROOT / "diagrams" / "joint_pd.yaml"),
           "--variant", "tuned", "--no-plots", "--out", str(ROOT / "out" / "bench-process")]
    imports = [sys.executable, "-c", "import casadi, numpy, scipy.integrate"]
    subprocess.run(cmd, check=True, capture_output=True)
    run_s, _ = timed(lambda: subprocess.run(cmd, check=True, capture_output=True), 3)
    import_s, _ = timed(lambda: subprocess.run(imports, check=True, capture_output=True), 3)
    return {"hrisim run (s)": run_s, "import casadi, numpy, scipy (s)": import_s,
            "difference (s)": run_s - import_s}


def memory_case() -> dict:
    """Peak resident memory of 60 s at 1 kHz with every signal logged (child process)."""
    cmd = [sys.executable, "-m", "hrisim.cli", "run", str(ROOT / "diagrams" / "joint_pd.yaml"),
           "--variant", "tuned", "--no-plots", "--log", "all", "--t-end", "60",
           "--out", str(ROOT / "out" / "bench-memory")]
    subprocess.run(cmd, check=True, capture_output=True)
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {"peak RSS (MB)": peak_kb / 1024}


def scale_case(sizes=(3, 7, 15, 30), repeats: int = 200) -> dict:
    """Model build time and per-call cost of forward dynamics and of one RK4 step."""
    import casadi as ca

    rows = {}
    for n in sizes:
        model = arm_model(load_robot(f"planar{n}"))
        start = time.perf_counter()
        fd = symbolic_function(n, "fd")
        build = time.perf_counter() - start
        q, qd, tau = (np.random.default_rng(n).normal(size=n) for _ in range(3))
        theta = model.theta
        buffer_fd, run_fd = _buffer_call(fd, [q, qd, tau, theta])
        x = ca.SX.sym("x", 2 * n)
        f = ca.Function("f", [x], [ca.vertcat(x[n:], fd(x[:n], x[n:], 0, theta))])
        h = 1e-3
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        step = ca.Function("step", [x], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        buffer_step, run_step = _buffer_call(step, [np.concatenate([q, qd])])
        fd_s, _ = timed(lambda f=run_fd: [f() for _ in range(repeats)], 3)
        step_s, _ = timed(lambda f=run_step: [f() for _ in range(repeats)], 3)
        row = {"build fd (s)": build, "fd instructions": fd.n_instructions(),
               "fd call (us)": 1e6 * fd_s / repeats, "RK4 step (us)": 1e6 * step_s / repeats}
        row.update(_pinocchio(n, model, q, qd, tau, repeats))
        rows[f"n = {n}"] = row
        del buffer_fd, buffer_step
    return rows


def _buffer_call(f, args):
    """A CasADi function called through its buffer interface (no conversion overhead)."""
    buf, run = f.buffer()
    arrays = [np.ascontiguousarray(a, dtype=float) for a in args]
    for i, a in enumerate(arrays):
        buf.set_arg(i, memoryview(a))
    out = [np.zeros(f.size1_out(i) * f.size2_out(i)) for i in range(f.n_out())]
    for i, o in enumerate(out):
        buf.set_res(i, memoryview(o))
    return (buf, arrays, out), run


def _pinocchio(n, model, q, qd, tau, repeats) -> dict:
    """Pinocchio's aba on the same arm, when the optional package is installed."""
    try:
        import pinocchio as pin
    except ImportError:
        return {"pinocchio aba (us)": None}
    p = model.params
    pm = pin.Model()
    parent = 0
    for i in range(n):
        placement = pin.SE3(np.eye(3), np.array([p.lengths[i - 1] if i else 0.0, 0, 0]))
        parent = pm.addJoint(parent, pin.JointModelRZ(), placement, f"j{i}")
        inertia = pin.Inertia(p.masses[i], np.array([p.com[i], 0, 0]),
                              np.diag([1e-9, p.inertias[i], p.inertias[i]]))
        pm.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    pm.gravity.linear = np.array([0, -p.gravity, 0])
    data = pm.createData()
    qdd_ref = model.eval("fd", q, qd, tau)
    qdd = pin.aba(pm, data, q, qd, tau)
    seconds, _ = timed(lambda: [pin.aba(pm, data, q, qd, tau) for _ in range(repeats)], 3)
    return {"pinocchio aba (us)": 1e6 * seconds / repeats,
            "pinocchio vs hrisim fd max diff": float(np.max(np.abs(qdd - qdd_ref)))}


def build_case() -> dict:
    """Symbolic generation and compilation of a diagram: first load and cached reload."""
    from hrisim.core import diagram

    diagram._CACHE.clear()
    first, _ = timed(lambda: load(ROOT / "diagrams" / "collision.yaml", "noise_KI10"), 1)
    cached, _ = timed(lambda: load(ROOT / "diagrams" / "collision.yaml", "noise_KI100"), 3)
    return {"first load + build (s)": first, "cached load (s)": cached}


def table(results: dict) -> str:
    lines = []
    for case, rows in results.items():
        if case == "machine":
            continue
        lines.append(f"\n## {case}")
        for label, row in rows.items():
            if isinstance(row, dict):
                cells = ", ".join(f"{k} = {_fmt(v)}" for k, v in row.items())
                lines.append(f"  {label:28s} {cells}")
            else:
                lines.append(f"  {label:28s} {_fmt(row)}")
    return "\n".join(lines)


def _fmt(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def ratios(rows: dict, baseline: str) -> None:
    base = rows[baseline]["s"]
    for row in rows.values():
        if isinstance(row, dict) and "s" in row:
            row[f"x {baseline}"] = row["s"] / base


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and cases")
    parser.add_argument("--json", type=Path, help="write the results as JSON")
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else 5
    results = {"machine": {"platform": platform.platform(), "python": sys.version.split()[0],
                           "cpus": __import__("os").cpu_count(),
                           "date": time.strftime("%Y-%m-%d")}}
    results["joint_pd --variant tuned (10 s, 1 ms log)"] = rows = joint_pd_case(repeats)
    ratios(rows, "CasADi cvodes")
    for name, variant in (("nullspace", "avoidance"), ("collision", "noise_KI10")):
        results[f"{name} --variant {variant} (10 s, 1 ms log)"] = diagram_case(name, variant,
                                                                                repeats)
    results["model build"] = build_case()
    results["whole process"] = process_case()
    if not args.quick:
        results["memory"] = memory_case()
    results["scale (links)"] = scale_case((3, 7) if args.quick else (3, 7, 15, 30))
    print(table(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
