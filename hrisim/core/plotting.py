"""Drawing a run's plots as PNG files (matplotlib, no screen needed)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .errors import DiagramError, Problem
from .outputs import output_path
from .yamlio import line_of

PLOT_KEYS = {"title", "signals", "file", "ylabel", "scale", "hlines"}
_SCALES = {"deg": 180 / np.pi, "1": 1.0}


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_file(spec: dict, index: int) -> str:
    title = spec.get("title", f"plot {index + 1}")
    return spec.get("file") or re.sub(r"[^A-Za-z0-9]+", "_", title).strip("_").lower() + ".png"


def check_plots(diagram) -> None:
    """Every plot names known keys and logged signals (raised before anything runs)."""
    problems = []
    for i, spec in enumerate(diagram.plots):
        line = line_of(diagram.plots, i)
        for key in spec:
            if key not in PLOT_KEYS:
                problems.append(Problem(str(diagram.path), line, f"plots[{i}]",
                                        f"unknown key '{key}'", f"use {sorted(PLOT_KEYS)}"))
        for name in spec.get("signals", []):
            if diagram.left_out(name):
                continue
            try:
                diagram.resolve_signal(name)
            except (KeyError, ValueError) as exc:
                problems.append(Problem(str(diagram.path), line, f"plots[{i}]", exc.args[0]))
    if problems:
        raise DiagramError(problems)


def draw_plots(result, out_dir: Path) -> list[Path]:
    """One PNG per entry of the diagram's ``plots:`` list; signals against time."""
    plt = _figure()
    written = []
    for i, spec in enumerate(result.diagram.plots):
        fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
        scale = _SCALES.get(str(spec.get("scale", "1")), 1.0)
        for name in spec.get("signals", []):
            values = result[name] * scale
            for k in range(values.shape[1]):
                label = f"{name}[{k}]" if values.shape[1] > 1 else name
                ax.plot(result.time, values[:, k], label=label, linewidth=1.2)
        for level in spec.get("hlines", []) or []:
            ax.axhline(float(level) * scale, color="k", linestyle="--", linewidth=0.8)
        ax.set_title(spec.get("title", ""))
        ax.set_xlabel("time (s)")
        ax.set_ylabel(spec.get("ylabel", ""))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        fig.tight_layout()
        path = output_path(out_dir, plot_file(spec, i))
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written
