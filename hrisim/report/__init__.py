"""``hrisim reproduce``: every scenario of the report's section 3, its figures and an index.

Each report figure is one run of a shipped diagram and variant. The page lists the figure,
its parameters and figures of merit, and says where the simulation disagrees with what the
report states rather than hiding it.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from ..core.outputs import write
from ..core.results import atomic_directory
from . import scenarios
from .claims import check_all
from .page import page
from .parts import (
    BEYOND,
    CONTACT,
    PANDA_CONTACT,
    PANDA_SATURATED,
    REACTIONS,
    parts,
    run_parts,
)
from .scenarios import DIAGRAMS


def reproduce(out_dir: str | Path, diagrams: Path = DIAGRAMS, workers: int | None = None,
              progress: bool | None = None) -> dict:
    """Run every figure's scenario and write ``out_dir/index.html`` with the figures.

    Parameters
    ----------
    out_dir : str or Path
        The report's folder.
    diagrams : Path
        The folder of the scenario diagrams.
    workers : int, optional
        Processes that run the scenarios (default: the cores; 1 runs them in this process).
        The rows do not depend on it.
    progress : bool, optional
        Show a progress line over the scenarios (default: when the output is a terminal).
    """
    started = time.perf_counter()
    with atomic_directory(out_dir, kind="report") as tmp:
        todo = parts(diagrams)
        done = run_parts(todo, diagrams, tmp, workers or os.cpu_count() or 1, progress)
        rows = {i: row for p in todo if p[0] == "figures" for i, row in done[p].items()}
        summary: dict = {"figures": [rows[i] for i in sorted(rows)],
                         "reactions": done.get((REACTIONS, ()))}
        check_all(scenarios.FIGURES, summary["figures"])
        for name in (CONTACT, BEYOND):
            if (name, ()) in done:
                summary[name] = done[(name, ())]
        for name, key in ((PANDA_CONTACT, "contact_safety"),
                          (PANDA_SATURATED, "contact_safety_saturated")):
            if (name, ()) in done and BEYOND in summary:
                summary[BEYOND][key] = done[(name, ())]
        summary["total_time_s"] = round(time.perf_counter() - started, 2)
        write(tmp / "summary.json", json.dumps(summary, indent=2))
        write(tmp / "index.html", page(summary))
    return summary
