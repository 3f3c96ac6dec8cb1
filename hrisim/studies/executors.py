"""Where a study's points run: one interface, several backends.

An executor takes an iterable of :class:`~hrisim.studies.points.Task` and yields each point's
row as it finishes, in any order (the rows carry their point index, and each point's noise
depends only on the study's root seed, the replicate and the block's name). A cluster
backend implements the same two members.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from collections.abc import Iterable, Iterator
from typing import Protocol

from .points import Task, run_point


class Executor(Protocol):
    name: str

    def run(self, tasks: Iterable[Task]) -> Iterator[dict]:
        """Run every task; yield each row as it finishes."""


class PointByPoint:
    """Every point in this process, one after the other."""

    name = "point-by-point"
    workers = 1

    def run(self, tasks: Iterable[Task]) -> Iterator[dict]:
        for task in tasks:
            yield run_point(task)


class ProcessPool:
    """A pool of ``workers`` processes (default: the cores). At most two tasks per worker are
    in flight, so memory stays bounded however many points the study has."""

    name = "process-pool"

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1

    def run(self, tasks: Iterable[Task]) -> Iterator[dict]:
        context = multiprocessing.get_context("spawn")  # no inherited CasADi or plot state
        pending: set[cf.Future] = set()
        with cf.ProcessPoolExecutor(self.workers, mp_context=context) as pool:
            for task in tasks:
                if len(pending) >= 2 * self.workers:
                    done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                    yield from (f.result() for f in done)
                pending.add(pool.submit(run_point, task))
            for future in cf.as_completed(pending):
                yield future.result()


def choose(workers: int | None) -> Executor:
    """``--workers 1`` runs in this process; otherwise a process pool."""
    return PointByPoint() if workers == 1 else ProcessPool(workers)
