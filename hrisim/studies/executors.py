"""Where a study's points run: one interface, several backends.

An executor takes an iterable of :class:`~hrisim.studies.points.Task` and yields each
:class:`~hrisim.studies.points.Finished` point as it finishes, in any order (the rows carry
their point index, and each point's noise depends only on the study's root seed, the
replicate and the block's name); the study writes them as they arrive. The process pool
and the Dask cluster (:mod:`hrisim.studies.cluster`) hand each worker groups of points of
one parameter point, run there by :func:`~hrisim.studies.batch.run_group` (in compiled
batches where the runs allow it).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import itertools
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from concurrent.futures.process import BrokenProcessPool
from typing import Protocol

from .batch import run_group, task_groups
from .cluster import DaskCluster
from .points import Finished, Task, run_point, worker_died

STOP_S = 2.0  # s a stopped pool's workers get to end on SIGTERM before they are killed


class Executor(Protocol):
    name: str

    def run(self, tasks: Iterable[Task]) -> Iterator[Finished]:
        """Run every task; yield each finished point as it finishes."""


def check(executor: Executor) -> None:
    """The executor's own check, if it has one (e.g. a scheduler that answers), made
    before the study writes anything."""
    getattr(executor, "check", lambda: None)()


class PointByPoint:
    """Every point in this process, one after the other."""

    name = "point-by-point"
    workers = 1

    def run(self, tasks: Iterable[Task]) -> Iterator[Finished]:
        for task in tasks:
            yield run_point(task)


class ProcessPool:
    """A pool of ``workers`` processes (default: the cores), each given up to ``chunk``
    points of one parameter point at a time (its loaded diagram is reused). At most two
    chunks per worker are in flight, so memory stays bounded however many points the study
    has.

    A worker that dies (a crash in native code, ``os._exit``) breaks the pool and every
    chunk in flight with it. Those points run again one by one, each alone in a pool of
    one worker, so that a death is the point's own: a point whose worker dies again is
    recorded as failed; the others finish, and the study goes on in a new pool.
    """

    name = "process-pool"

    def __init__(self, workers: int | None = None, chunk: int = 16):
        self.workers = workers or os.cpu_count() or 1
        self.chunk = chunk

    def run(self, tasks: Iterable[Task]) -> Iterator[Finished]:
        groups = task_groups(tasks, self.chunk)
        while lost := (yield from self._until_broken(groups)):
            yield from _one_by_one(lost)

    def _until_broken(self, groups: Iterator[list[Task]]):
        """Run ``groups`` and yield their points; return the tasks in flight when a worker
        died (nothing when every group finished)."""
        pending: dict[cf.Future, list[Task]] = {}
        with process_pool(self.workers) as pool:
            for group in itertools.chain(groups, [None]):
                while pending and (group is None or len(pending) >= 2 * self.workers):
                    done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                    for future in done:
                        if isinstance(future.exception(), BrokenProcessPool):
                            return (group or []) + (yield from _salvage(pending))
                        del pending[future]
                        yield from future.result()
                if group is not None:
                    try:
                        pending[pool.submit(run_group, group)] = group
                    except BrokenProcessPool:
                        return group + (yield from _salvage(pending))
        return []


def _salvage(pending: dict[cf.Future, list[Task]]):
    """Yield the points of the chunks that finished before the pool broke; return the
    tasks of the others."""
    lost = []
    for future, group in pending.items():
        if isinstance(future.exception(), BrokenProcessPool):
            lost += group
        else:
            yield from future.result()
    return lost


def _one_by_one(tasks: list[Task]) -> Iterator[Finished]:
    """Each of ``tasks`` alone in a pool of one worker (a new one after each death)."""
    remaining = list(tasks)
    while remaining:
        with process_pool(1) as pool:
            while remaining:
                try:
                    rows = pool.submit(run_group, remaining[0:1]).result()
                except BrokenProcessPool as exc:
                    yield worker_died(remaining.pop(0), exc, tries=2)
                    break
                remaining.pop(0)
                yield from rows


@contextlib.contextmanager
def process_pool(workers: int) -> Iterator[cf.ProcessPoolExecutor]:
    """A pool of ``workers`` processes that die with this one: on leaving the block by an
    exception (Ctrl-C, SIGTERM, a lost point) its workers are stopped at once, and each
    worker is killed by the system when the study's process dies (even by SIGKILL)."""
    context = multiprocessing.get_context("spawn")  # no inherited CasADi or plot state
    before = set(multiprocessing.active_children())
    pool = cf.ProcessPoolExecutor(workers, mp_context=context, initializer=_die_with,
                                  initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        workers = [p for p in multiprocessing.active_children() if p not in before]
        for process in workers:
            process.terminate()
        deadline = time.monotonic() + STOP_S  # one wait for them all, then the rest killed
        for process in workers:
            process.join(max(deadline - time.monotonic(), 0))
            if process.is_alive():
                process.kill()
        pool.shutdown()  # its workers gone, the pool closes its queues (no leaked locks)
        raise
    pool.shutdown()


def _die_with(parent: int) -> None:
    """In a pool worker: be killed when the process ``parent`` dies (Linux), or exit now
    if it already has; on SIGTERM, end as Python does (its locks released), or at once
    when the signal lands where Python cannot raise (a finalizer). Progress bars here lock
    with a thread lock: a worker that is killed leaves no semaphore behind."""
    from tqdm import tqdm

    signal.signal(signal.SIGTERM, _exit_now)
    sys.unraisablehook = _exit_if_swallowed
    tqdm.set_lock(threading.RLock())  # not its default semaphore, which a kill would leak
    with contextlib.suppress(AttributeError, OSError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:
        os._exit(1)


def _exit_now(signum, frame):
    sys.exit(128 + signum)


def _exit_if_swallowed(unraisable) -> None:
    """A SIGTERM's exit raised inside a finalizer or weakref callback, where Python would
    print it and go on: exit with its code, silently; any other unraisable as Python does."""
    if isinstance(unraisable.exc_value, SystemExit):
        os._exit(unraisable.exc_value.code)
    sys.__unraisablehook__(unraisable)


_PR_SET_PDEATHSIG = 1


def choose(workers: int | None, scheduler: str | None = None,
           dask_local: int | None = None) -> Executor:
    """A Dask cluster for ``scheduler`` (an address) or ``dask_local`` (start a LocalCluster
    of that many worker processes); else ``workers`` 1 runs in this process, and otherwise
    a process pool."""
    if scheduler or dask_local:
        return DaskCluster(scheduler, dask_local)
    return PointByPoint() if workers == 1 else ProcessPool(workers)
