"""A 256-seed Monte Carlo of the collision diagram: a study against a loop of simulate.

    python benchmarks/studies.py [--seeds 256] [--t-end 2]

Prints the wall time of each way to run the same 256 noise realisations and the detection
metrics they give (the same for every way but the loop, whose seeds are 0..N-1):

- loop: ``hrisim.load(..., set={"noise.seed": k}).simulate()`` for each k, as a script does;
- loop, one diagram: one loaded diagram reseeded between runs (what the study's workers do);
- study point by point, batched in one process, and in a pool of 2 processes.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from hrisim.analysis import metrics

import hrisim
from hrisim.studies import PointByPoint, ProcessPool
from hrisim.studies.batch import Batched
from hrisim.studies.points import reseed

DIAGRAM = Path(__file__).resolve().parents[1] / "diagrams" / "collision.yaml"
METRIC = "detection:threshold=2"


def _loop(n: int, t_end: float, reload: bool) -> float:
    start = time.perf_counter()
    d = hrisim.load(DIAGRAM)
    for k in range(n):
        if reload:
            d = hrisim.load(DIAGRAM, set={"noise.seed": k})
        else:
            reseed(d, 2026, k)
        res = d.simulate(t_end=t_end, log=["observer.r"], progress=False)
        metrics.detection(res.time, res["observer.r"], 2.0, 1.0)
    return time.perf_counter() - start


def _study(n: int, t_end: float, executor) -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        df = hrisim.sweep(DIAGRAM, seeds=n, seed=2026, t_end=t_end, metrics=[METRIC],
                          out=Path(out) / "s", executor=executor)
        wall = time.perf_counter() - start
    assert (df["status"] == "ok").all()
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=256)
    parser.add_argument("--t-end", type=float, default=2.0)
    args = parser.parse_args()
    n, t_end = args.seeds, args.t_end
    rows = [("loop of load(set noise.seed) + simulate", _loop(n, t_end, True)),
            ("loop of simulate, one diagram reseeded", _loop(n, t_end, False)),
            ("study, point by point", _study(n, t_end, PointByPoint())),
            ("study, batched in one process", _study(n, t_end, Batched())),
            ("study, process pool of 2", _study(n, t_end, ProcessPool(2)))]
    base = rows[0][1]
    print(f"{n} seeds of {DIAGRAM.name}, t_end {t_end:g} s:")
    for name, wall in rows:
        print(f"  {name:42s} {wall:7.2f} s  {base / wall:5.1f} x the loop")


if __name__ == "__main__":
    main()
