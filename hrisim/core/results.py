"""Results of a run: signals by name, and writing them (npz, CSV, manifest, plots) atomically."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np


class Result:
    """Logged signals of one run, indexed by name: ``res["robot.q"]`` (samples x width)."""

    def __init__(self, diagram, trace, names: list[str], settings):
        self.diagram = diagram
        self.time = trace.time
        self.events = trace.events
        self.method = trace.method
        self.settings = settings
        self.signals: dict[str, np.ndarray] = {}
        for name in names:
            block, port = diagram.resolve_signal(name)
            self.signals[name] = np.ascontiguousarray(trace.y[:, trace.columns[(block, port)]],
                                                      dtype=float)
        self.wall_time = 0.0

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.signals:
            return self.signals[name]
        block, port = self.diagram.resolve_signal(name)
        return self.signals[f"{block}.{port}"]

    def __contains__(self, name: str) -> bool:
        return name in self.signals

    def unit(self, name: str) -> str | None:
        """The unit its block declares for signal ``name`` (None when it declares none)."""
        block, port = self.diagram.resolve_signal(name)
        return self.diagram.blocks[block].d.outputs[port].unit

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
    def manifest(self, status: str = "ok", error: str | None = None) -> dict:
        d = self.diagram
        return manifest(d, self.settings, status, error, self.wall_time, self.method,
                        self.events)

    def write(self, out_dir: str | Path, plots: bool = True) -> Path:
        """Write signals.npz, signals.csv (headers ``block.port[i] (unit)``), manifest.json
        and the diagram's plots into ``out_dir``; the directory appears only once everything
        is written."""
        with atomic_directory(out_dir) as tmp:
            np.savez(tmp / "signals.npz", time=self.time, **self.signals)
            header, columns = ["time (s)"], [self.time[:, None]]
            for name, values in self.signals.items():
                unit = f" ({self.unit(name)})" if self.unit(name) else ""
                header += [f"{name}[{i}]{unit}" for i in range(values.shape[1])]
                columns.append(values)
            np.savetxt(tmp / "signals.csv", np.hstack(columns), delimiter=",",
                       header=",".join(header), comments="", fmt="%.10g")
            if plots:
                from .plotting import draw_plots

                draw_plots(self, tmp)
            (tmp / "manifest.json").write_text(json.dumps(self.manifest(), indent=2))
        return Path(out_dir)


def _versions() -> dict[str, str]:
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


def manifest(diagram, settings, status, error, wall_time, method=None, events=()) -> dict:
    """What a run was: the diagram and its hash, variant, parameters, seeds, solver, versions."""
    path = Path(diagram.path)
    return {
        "status": status,
        "error": error,
        "diagram": str(path),
        "diagram_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "variant": diagram.variant,
        "overrides": {k: v for k, v in diagram.overrides.items() if not k.startswith("__")},
        "disabled": sorted(diagram.disabled),
        "parameters": diagram.parameters(),
        "seeds": diagram.seeds(),
        "solver": {**vars(settings), "method_used": method},
        "events": [list(e) for e in events],
        "versions": _versions(),
        "git_revision": _git_revision(path.resolve().parent),
        "wall_time_s": wall_time,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


class atomic_directory:
    """Build a directory under a temporary name; rename it into place only on success.

    A failed or interrupted run leaves no directory that looks complete.
    """

    def __init__(self, target: str | Path):
        self.target = Path(target)

    def __enter__(self) -> Path:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.partial-",
                                         dir=self.target.parent))
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return False
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.tmp, 0o777 & ~umask)  # mkdtemp makes it private
        if self.target.exists():
            old = self.target.with_name(f".{self.target.name}.old-{os.getpid()}")
            os.replace(self.target, old)
            os.replace(self.tmp, self.target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(self.tmp, self.target)
        return False
