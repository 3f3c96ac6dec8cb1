"""How long the ``hrisim`` command takes to start, against importing its numeric libraries.

    python benchmarks/startup.py [--repeat 7] [--diagram diagrams/free_fall.yaml]

Each command runs in a fresh interpreter (as a user's shell starts it), ``--repeat`` times,
the commands in turn; the best wall time of each is printed with its ratio to the best time
of ``python -c "import casadi, numpy, scipy"`` (the bare imports every run needs).
``import pint`` with its unit registry, which reading a value with a unit needs, is shown
for comparison.
``hrisim --help`` should take at most 0.2 s, and ``hrisim run`` of a small diagram at most
the bare imports plus 0.3 s.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BARE = [sys.executable, "-c", "import casadi, numpy, scipy"]
HRISIM = [str(Path(sys.executable).with_name("hrisim"))]  # the console script a user runs


def wall_time(command: list[str]) -> float:
    """The wall time of one run of ``command`` (it must exit 0), with Python's bytecode
    cache on as a user's shell has it (a PYTHONDONTWRITEBYTECODE in the environment would
    make every start compile hrisim's sources again, about 0.2 s)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=ROOT, env=env)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--diagram", default="diagrams/free_fall.yaml")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        commands = {
            "import casadi, numpy, scipy": BARE,
            "  ... and pint, its unit registry": [
                *BARE[:2], BARE[2] + "; from hrisim.core.units import registry; registry()"],
            "hrisim --help": [*HRISIM, "--help"],
            f"hrisim run {args.diagram}": [*HRISIM, "run", args.diagram, "--no-plots",
                                           "--out", str(Path(folder) / "run")],
        }
        times = dict.fromkeys(commands, float("inf"))
        for _ in range(args.repeat):  # in turn, so that a busy moment slows all of them
            for name, command in commands.items():
                times[name] = min(times[name], wall_time(command))
    bare = times["import casadi, numpy, scipy"]
    for name, seconds in times.items():
        print(f"{name:40s} {seconds:6.3f} s  ({seconds / bare:4.2f} x the bare imports, "
              f"{seconds - bare:+6.3f} s)")


if __name__ == "__main__":
    main()
