"""Results of a run: signals by name, and writing them (npz, CSV, manifest, plots) atomically."""

from __future__ import annotations

import hashlib
import json
import subprocess
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from .limits import limit_check
from .outputs import write, writing
from .port_units import port_unit
from .resultdir import atomic_directory

__all__ = ["Result", "atomic_directory", "manifest"]


class Result:
    """Logged signals of one run, indexed by name: ``res["robot.q"]`` (samples x width)."""

    def __init__(self, diagram, trace, names: list[str], settings):
        self.diagram = diagram
        self.time = trace.time
        self.events = trace.events
        self.method = trace.method
        self.warnings = list(trace.warnings)
        self.settings = settings
        self.signals: dict[str, np.ndarray] = {}
        for name in names:
            block, port = diagram.resolve_signal(name)
            self.signals[name] = np.ascontiguousarray(trace.y[:, trace.columns[(block, port)]],
                                                      dtype=float)
        self.wall_time = 0.0
        self._limits = None

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.signals:
            return self.signals[name]
        block, port = self.diagram.resolve_signal(name)
        return self.signals[f"{block}.{port}"]

    def __contains__(self, name: str) -> bool:
        return name in self.signals

    def unit(self, name: str) -> str | None:
        """The unit of signal ``name``: the one its block declares, else the one of the
        inputs it drives when they agree (a Sum's out driving a torque); None otherwise."""
        block, port = self.diagram.resolve_signal(name)
        return port_unit(self.diagram, block, port, "outputs")

    def at(self, name: str, t: float) -> np.ndarray:
        """The logged value of ``name`` at the log time closest to ``t``."""
        return self[name][int(np.argmin(np.abs(self.time - t)))]

    def to_dataframe(self):
        """A pandas DataFrame with one column per signal element (needs pandas)."""
        import pandas as pd

        columns = {"time": self.time}
        for name, values in self.signals.items():
            for i in range(values.shape[1]):
                columns[f"{name}[{i}]" if values.shape[1] > 1 else name] = values[:, i]
        return pd.DataFrame(columns)

    # -- writing --------------------------------------------------------------------------------
    def limits(self) -> dict:
        """The rated port limits against the logged signals (:func:`.limits.limit_check`)."""
        if self._limits is None:
            self._limits = limit_check(self)
        return self._limits

    def manifest(self, status: str = "ok", error: str | None = None) -> dict:
        d = self.diagram
        return manifest(d, self.settings, status, error, self.wall_time, self.method,
                        self.events, self.warnings, self.limits())

    def write(self, out_dir: str | Path, plots: bool = True) -> Path:
        """Write signals.npz, signals.csv (headers ``block.port[i] (unit)``), manifest.json
        and the diagram's plots into ``out_dir``; the directory appears only once everything
        is written."""
        with atomic_directory(out_dir) as tmp:
            with writing(tmp / "signals.npz") as file:
                np.savez(file, time=self.time, **self.signals)
            header, columns = ["time (s)"], [self.time[:, None]]
            for name, values in self.signals.items():
                unit = f" ({self.unit(name)})" if self.unit(name) else ""
                header += [f"{name}[{i}]{unit}" for i in range(values.shape[1])]
                columns.append(values)
            with writing(tmp / "signals.csv") as file:
                np.savetxt(file, np.hstack(columns), delimiter=",", header=",".join(header),
                           comments="", fmt="%.10g")
            if plots:
                from .plotting import draw_plots

                draw_plots(self, tmp)
            write(tmp / "manifest.json", json.dumps(self.manifest(), indent=2))
        return Path(out_dir)


def versions() -> dict[str, str]:
    """The versions of hrisim and the libraries a result depends on, by package name."""
    out = {}
    for name in ("hrisim", "casadi", "numpy", "scipy", "control", "fmpy", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def _git_revision(path: Path) -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=path, capture_output=True,
                              text=True, timeout=5, check=True).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def manifest(diagram, settings, status, error, wall_time, method=None, events=(),
             warnings=(), limits=None) -> dict:
    """What a run was: the diagram and its hash, variant, parameters, seeds, solver, versions,
    the trust decision it was loaded under (what it allowed and where it came from), and
    where its signals went past the rated limits of its ports (``limits``, see
    :func:`.limits.limit_check`; None for a run that did not finish) and the signals its
    plots draw in degrees (``display_units``)."""
    from .plotting import display_units

    path = Path(diagram.path)
    return {
        "status": status,
        "error": error,
        "diagram": str(path.resolve()),  # absolute: the run can be read from anywhere
        "diagram_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "variant": diagram.variant,
        "overrides": {k: v for k, v in diagram.overrides.items() if not k.startswith("__")},
        "disabled": sorted(diagram.disabled),
        "parameters": diagram.parameters(),
        "seeds": diagram.seeds(),
        "trust": diagram.trust.to_json(),
        "solver": {**vars(settings), "method_used": method},
        "events": [list(e) for e in events],
        "warnings": list(warnings),
        "limits": limits,
        "display_units": display_units(diagram),
        "versions": versions(),
        "git_revision": _git_revision(path.resolve().parent),
        "wall_time_s": wall_time,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
