"""The parts of ``hrisim reproduce`` as independent tasks: each report figure, the collision
reactions, the contact table and the runs beyond the report. Each part writes only its own
files into the report's folder and returns its rows, so the parts run in any order, in this
process or in a pool of processes, and give the same rows."""

from __future__ import annotations

import time
from concurrent.futures import as_completed
from pathlib import Path

from ..core.diagram import load
from . import scenarios
from .beyond import run_beyond
from .contact import PANDA_DIAGRAM, contact_table, panda_contact_table
from .figures import draw_figure, torque_signal
from .scenarios import loggable, merits, observations, run_reactions, scenario_files

REACTIONS, CONTACT, BEYOND = "reactions", "contact_safety", "beyond"
PANDA_CONTACT = "panda_contact_safety"
PANDA_SATURATED = "panda_contact_saturated"


def parts(diagrams: Path) -> list[tuple]:
    """The parts to run for the scenario folder ``diagrams``: ``("figures", (i, ...))`` for
    the report figures of each diagram (one part, so the diagram's compiled functions are
    built once), then those of the reactions, the contact table and the Panda and UR5 runs
    whose diagrams the folder has, and the Panda's contact tables (ideal and saturating
    motors)."""
    by_diagram: dict[str, list[int]] = {}
    for i, fig in enumerate(scenarios.FIGURES):
        by_diagram.setdefault(fig.diagram, []).append(i)
    panda_contact = (diagrams / PANDA_DIAGRAM).exists()
    present = {REACTIONS: (diagrams / "collision_reaction.yaml").exists(),
               CONTACT: (diagrams / "human_contact.yaml").exists(),
               BEYOND: (diagrams / "panda").is_dir(),
               PANDA_CONTACT: panda_contact, PANDA_SATURATED: panda_contact}
    return ([("figures", tuple(group)) for group in by_diagram.values()]
            + [(name, ()) for name, there in present.items() if there])


def run_part(part: tuple, diagrams: Path, out: Path, progress=None):
    """Run one part into the folder ``out``; its rows for the summary (for ``"figures"``,
    ``{figure index: row}``)."""
    kind, indices = part
    if kind == "figures":
        return {i: figure_row(scenarios.FIGURES[i], load, diagrams, out, progress)
                for i in indices}
    if kind == REACTIONS:
        return run_reactions(load, diagrams / "collision_reaction.yaml", out, progress)
    if kind == CONTACT:
        return contact_table(load, diagrams / "human_contact.yaml", progress)
    if kind == PANDA_CONTACT:
        return panda_contact_table(load, diagrams, progress)
    if kind == PANDA_SATURATED:
        return panda_contact_table(load, diagrams, progress, saturated=True)
    return run_beyond(load, diagrams, out, progress)


def figure_row(fig: scenarios.Figure, load, diagrams: Path, out: Path, progress=None) -> dict:
    """Run the scenario of one report figure; its row of the summary."""
    d = load(diagrams / f"{fig.diagram}.yaml", fig.variant)
    names = ["robot.q", "robot.qdot", "robot.x", "robot.m_kin", "observer.r",
             "contact.tau_ext", torque_signal(d)]
    t0 = time.perf_counter()
    res = d.simulate(log=loggable(d, names), progress=progress)
    m = merits(fig, d, res)
    overrides = (d.loaded.data.get("variants") or {}).get(fig.variant) or {}
    return {
        "figure": fig.number, "title": fig.title, "diagram": f"{fig.diagram}.yaml",
        "variant": fig.variant, "parameters": {k: str(v) for k, v in overrides.items()},
        "report_says": fig.report_says, "merits": m, "doubt": fig.doubt,
        "image": draw_figure(fig, d, res, out),
        "files": scenario_files(fig, d, res, out, diagrams),
        "observations": observations(fig, m), "method": res.method,
        "run_time_s": round(time.perf_counter() - t0, 3)}


def run_parts(todo: list[tuple], diagrams: Path, out: Path, workers: int,
              progress: bool | None = None) -> dict:
    """Run every part of ``todo`` (in this process when ``workers`` is 1, else in a pool of
    ``workers`` processes) with a progress line counting the scenarios; ``{part: rows}``."""
    from tqdm import tqdm

    def size(part):
        return len(part[1]) or 1

    bar = tqdm(total=sum(size(p) for p in todo), unit="scenario", desc="reproduce",
               dynamic_ncols=True, disable=None if progress is None else not progress)
    done: dict = {}
    with bar:
        if workers == 1:
            for part in todo:
                done[part] = run_part(part, diagrams, out)
                bar.update(size(part))
            return done
        from hrisim.studies.executors import process_pool

        with process_pool(min(workers, len(todo))) as pool:
            # the runs beyond the report and the Panda contact tables (the longest) first
            longest = (BEYOND, PANDA_CONTACT, PANDA_SATURATED)
            futures = {pool.submit(run_part, part, diagrams, out): part
                       for part in sorted(todo, key=lambda p: p[0] not in longest)}
            for future in as_completed(futures):
                done[futures[future]] = future.result()
                bar.update(size(futures[future]))
    return done
