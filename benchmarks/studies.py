"""Studies at speed: 256 collision runs (noise_KI10, 10 s at 1 kHz, 256 seeds) five ways.

    python benchmarks/studies.py [--seeds 256] [--t-end 10] [--memory-points 10000]

- (a) a loop of ``Diagram.simulate`` (one diagram reseeded between runs), interpreted;
- (b) the interpreted batch in one process (:class:`~hrisim.studies.batch.Batched`);
- (c) the compiled batch in one process (one core) and in a process pool on all cores;
- (d) a Dask LocalCluster of 2 workers (compiled), its start included, and the same cluster
  already running (as ``--scheduler`` finds one);
- (e) the process pool of 2 (compiled; and interpreted, as before compilation);
- (d) against (e) again, in pairs run one right after the other (the median of 5 ratios).

Each study's time is the executor's wall time from ``study.json`` (running and writing the
points, not drawing the study's figures); CPU seconds are this process's (a, b, c one core).
Also measured: one cvodes run with its right-hand side and Jacobian compiled or not; the
CPU time per point and tick of compiled batches of several sizes (what
:data:`hrisim.studies.batch.BATCH` is chosen from), and the peak resident memory of a
metrics-only study of 10^4 points (the study's process and its workers, summed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "collision.yaml"
VARIANT = "noise_KI10"
METRIC = "detection:threshold=2"


def _loop(n: int, t_end: float) -> dict:
    from hrisim.analysis import metrics

    import hrisim
    from hrisim.studies.points import reseed

    d = hrisim.load(DIAGRAM, VARIANT)
    d.simulate(t_end=0.01, log=["observer.r"], progress=False)  # built once, as a study's
    wall, cpu = time.perf_counter(), time.process_time()
    for k in range(n):
        reseed(d, 2026, k)
        res = d.simulate(t_end=t_end, log=["observer.r"], progress=False)
        metrics.detection(res.time, res["observer.r"], 2.0, 1.0)
    return {"s": time.perf_counter() - wall, "cpu s": time.process_time() - cpu}


class _Timed:
    """``executor`` and the CPU seconds this process spent in it (its points, not the
    study's figures)."""

    def __init__(self, executor):
        self.executor, self.name, self.cpu = executor, executor.name, 0.0
        self.workers = getattr(executor, "workers", None)

    def run(self, tasks):
        start = time.process_time()
        yield from self.executor.run(tasks)
        self.cpu = time.process_time() - start


def _study(n: int, t_end: float, executor, compile: bool) -> dict:
    import hrisim

    timed = _Timed(executor)
    with tempfile.TemporaryDirectory() as out:
        df = hrisim.sweep(DIAGRAM, variant=VARIANT, seeds=n, seed=2026, t_end=t_end,
                          metrics=[METRIC], out=Path(out) / "s", executor=timed,
                          compile=compile, bands=False)
        info = json.loads((Path(out) / "s" / "study.json").read_text())
    assert (df["status"] == "ok").all(), df["message"].tolist()[:3]
    row = {"s": info["executor"]["wall_time_s"]}
    if executor.name in ("batch", "point-by-point"):  # in this process: its CPU time
        row["cpu s"] = timed.cpu
    return row


def speed_case(n: int = 256, t_end: float = 10.0) -> dict:
    """The table of the five ways, with throughput ratios against the loop (a)."""
    from hrisim.studies import ProcessPool
    from hrisim.studies.batch import BATCH, Batched
    from hrisim.studies.cluster import DaskCluster

    cores = os.cpu_count() or 1
    _study(2, 0.01, Batched(BATCH), True)  # the compiled libraries exist before timing
    rows = {"(a) loop of Diagram.simulate": _loop(n, t_end),
            "(b) interpreted batch, 1 process": _study(n, t_end, Batched(BATCH), False),
            "(c) compiled batch, 1 process": _study(n, t_end, Batched(BATCH), True),
            f"(c) compiled batch, pool of {cores}": _study(n, t_end, ProcessPool(cores), True),
            "(d) Dask LocalCluster of 2, compiled": _study(n, t_end, DaskCluster(local=2),
                                                           True),
            "(d) Dask cluster of 2 already running, compiled": _running_cluster(n, t_end),
            "(e) process pool of 2, compiled": _study(n, t_end, ProcessPool(2), True),
            "(e) process pool of 2, interpreted": _study(n, t_end, ProcessPool(2), False)}
    base = rows["(a) loop of Diagram.simulate"]["s"]
    for row in rows.values():
        row["points/s"] = n / row["s"]
        row["x (a)"] = base / row["s"]
    dask, pool = (rows[k]["s"] for k in ("(d) Dask LocalCluster of 2, compiled",
                                         "(e) process pool of 2, compiled"))
    rows["(d) / (e) wall"] = dask / pool
    rows["(d) running / (e) wall"] = (
        rows["(d) Dask cluster of 2 already running, compiled"]["s"] / pool)
    return rows


def dask_against_pool_case(pairs: int = 5, n: int = 256, t_end: float = 10.0) -> dict:
    """(d) / (e) measured ``pairs`` times, one right after the other, so that both see the
    same load on the machine: the median ratio and its range."""
    import statistics

    from hrisim.studies import ProcessPool
    from hrisim.studies.cluster import DaskCluster

    ratios = [_study(n, t_end, DaskCluster(local=2), True)["s"] /
              _study(n, t_end, ProcessPool(2), True)["s"] for _ in range(pairs)]
    return {"pairs": pairs, "median (d) / (e)": statistics.median(ratios),
            "lowest": min(ratios), "highest": max(ratios)}


def _running_cluster(n: int, t_end: float) -> dict:
    """(d) on a LocalCluster started before the clock runs, reached by its address."""
    from hrisim.studies.cluster import DaskCluster, local_cluster

    with local_cluster(2) as cluster:
        return _study(n, t_end, DaskCluster(scheduler=cluster.scheduler_address), True)


def batch_sizes_case(n: int = 32, t_end: float = 10.0, sizes=(1, 2, 4, 8, 16)) -> dict:
    """CPU microseconds per point and tick of compiled (and interpreted) batches."""
    from hrisim.studies.batch import Batched

    ticks = round(t_end * 1000)
    rows = {}
    for compiled in (True, False):
        for size in sizes if compiled else (1, 4):
            cpu = _study(n, t_end, Batched(size), compiled)["cpu s"]
            label = f"{'compiled' if compiled else 'interpreted'} batch of {size}"
            rows[label] = {"us per point-tick": 1e6 * cpu / (n * ticks)}
    return rows


def cvodes_case(repeats: int = 7) -> dict:
    """CPU time of one cvodes run (joint_pd tuned, 10 s, 1 ms log) with the right-hand side
    and its Jacobian interpreted or compiled (median of ``repeats``), and the difference."""
    import numpy as np

    import hrisim
    from hrisim.core.compiled import compile_mode

    d = hrisim.load(DIAGRAM.parent / "joint_pd.yaml", "tuned")
    rows, q = {}, {}
    for compiled in (False, True):
        with compile_mode(compiled):
            d.simulate(t_end=10, log=["robot.q"], progress=False)
            times = []
            for _ in range(repeats):
                start = time.process_time()
                res = d.simulate(t_end=10, log=["robot.q"], progress=False)
                times.append(time.process_time() - start)
        label = "compiled rhs + Jacobian" if compiled else "interpreted"
        rows[label] = {"cpu ms": 1e3 * sorted(times)[repeats // 2], "method": res.method}
        q[compiled] = res["robot.q"]
    rows["interpreted / compiled"] = rows["interpreted"]["cpu ms"] / \
        rows["compiled rhs + Jacobian"]["cpu ms"]
    rows["max |q compiled - q interpreted| (rad)"] = float(np.max(np.abs(q[True] - q[False])))
    return rows


MEMORY_SCRIPT = """
import sys, tempfile
from pathlib import Path
import hrisim
from hrisim.studies import ProcessPool
n, out = int(sys.argv[1]), sys.argv[2]
df = hrisim.sweep(sys.argv[3], variant="noise_KI10", seeds=n, seed=1, t_end=0.05,
                  metrics=["detection:threshold=2"], out=out, executor=ProcessPool(2),
                  bands=False)
assert len(df) == n and (df["status"] == "ok").all()
"""


def memory_case(n: int = 10_000) -> dict:
    """Peak resident memory of a metrics-only study of ``n`` points (50 ms runs, a pool of
    2): the study's process and its workers, sampled every 0.2 s and summed."""
    import psutil

    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        process = subprocess.Popen([sys.executable, "-c", MEMORY_SCRIPT, str(n),
                                    str(Path(out) / "s"), str(DIAGRAM)])
        parent, peak, largest = psutil.Process(process.pid), 0, 0
        while process.poll() is None:
            try:
                sizes = [p.memory_info().rss for p in [parent, *parent.children(True)]]
            except psutil.Error:
                continue
            peak, largest = max(peak, sum(sizes)), max(largest, max(sizes))
            time.sleep(0.2)
        assert process.returncode == 0
    return {"points": n, "peak RSS, all processes (MB)": peak / 2**20,
            "peak RSS, largest process (MB)": largest / 2**20,
            "under 1 GB": peak < 2**30, "wall (s)": time.perf_counter() - start}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=256)
    parser.add_argument("--t-end", type=float, default=10.0)
    parser.add_argument("--memory-points", type=int, default=10_000)
    args = parser.parse_args()
    results = {"cvodes": cvodes_case(),
               "speed": speed_case(args.seeds, args.t_end),
               "(d) against (e)": dask_against_pool_case(5, args.seeds, args.t_end),
               "batch size": batch_sizes_case(32, args.t_end),
               "memory": memory_case(args.memory_points)}
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run import table

    print(table(results))


if __name__ == "__main__":
    main()
