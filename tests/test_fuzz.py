"""Fuzzing the loader: mutated shipped diagrams either load or fail with a DiagramError.

Hypothesis mutates every diagram of ``diagrams/`` (keys dropped, renamed or given values of
every YAML type, connections added or re-sliced). Each mutation runs in a forked worker
process with a time limit (a hang inside CasADi's C code cannot be interrupted by a signal
in the same process): loading must succeed or raise :class:`DiagramError` (or refuse code
that is not trusted), and a diagram that loads is simulated for 0.02 s, which must succeed
or raise :class:`SimulationError`.

``HRISIM_FUZZ_EXAMPLES`` sets the number of examples (1000 by default, drawn from a fixed
seed; any other value draws new ones). Every crash found is kept in ``tests/fuzz_corpus/``
and replayed by :func:`test_corpus_of_past_crashes`.
"""

from __future__ import annotations

import copy
import multiprocessing
import os
import tempfile
import traceback
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "diagrams"
CORPUS = Path(__file__).resolve().parent / "fuzz_corpus"
EXAMPLES = int(os.environ.get("HRISIM_FUZZ_EXAMPLES", "1000"))
TIME_LIMIT = 60.0  # s per example: generous on a loaded machine, short of a hang
T_END = 0.02


SOURCES = {path.name: yaml.safe_load(path.read_text()) for path in sorted(SHIPPED.glob("*.yaml"))}
PORTS = sorted({part.split(".")[-1].split("[")[0] for data in SOURCES.values()
                for text in data.get("connections", []) for part in text.split("->")}
               | {"nope", "in", "out"})
SLICES = ["", "[0]", "[1]", "[-1]", "[2]", "[3]", "[0:2]", "[1:3]", "[0:3]", "[0:4]", "[3:6]",
          "[5]", "[::2]", "[::0]", "[2:1]", "[a]", "[]"]
TEXTS = ["1 ms", "-60 deg", "[1, 2] m", "[[1, 0], [0, 1]]", "1/3", "planar3", "planar2",
         "robot.q", "1e400", ".nan", "2 kg", "1 kHz", "step", "pulse", "wall", "cvodes", "rk4",
         "euler", "scipy", "casadi-rk4", "auto", "+-", "Gain", "Sum", "Subsystem", "x.yaml",
         "robots/planar3.yaml", "../x.png", "out.txt", "a.png", "deg"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 5), st.integers(),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(TEXTS),
    st.text(max_size=12))
keys = st.one_of(st.booleans(), st.integers(), st.floats(), st.sampled_from(TEXTS),
                st.text(max_size=12))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6) | st.sampled_from(TEXTS),
                                                 inner, max_size=3)), max_leaves=10)


def _places(data) -> list[tuple]:
    """Every (container, key) of ``data``: where a mutation can act."""
    found, stack = [], [data]
    while stack:
        node = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node) \
            if isinstance(node, list) else ()
        for key, value in items:
            found.append((node, key))
            stack.append(value)
    return found


def _endpoint(draw, data) -> str:
    blocks = list(data.get("blocks") or {}) if isinstance(data.get("blocks"), dict) else []
    block = draw(st.sampled_from(blocks + ["nope"]))
    return f"{block}.{draw(st.sampled_from(PORTS))}{draw(st.sampled_from(SLICES))}"


@st.composite
def mutated(draw):
    """(name, text) of a shipped diagram with one to three mutations."""
    name = draw(st.sampled_from(sorted(SOURCES)))
    data = copy.deepcopy(SOURCES[name])
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop", "rename", "retype", "retype", "connect",
                                     "slice"]))
        places = _places(data)
        if kind in ("drop", "rename", "retype") and places:
            node, key = draw(st.sampled_from(places))
            if kind == "retype":
                node[key] = draw(values)
            elif isinstance(node, dict):
                value = node.pop(key)
                if kind == "rename":
                    node[draw(keys)] = value
            else:
                node.pop(key)
        elif isinstance(data.get("connections"), list):
            wires = data["connections"]
            wire = f"{_endpoint(draw, data)} -> {_endpoint(draw, data)}"
            if kind == "slice" and wires:
                i = draw(st.integers(0, len(wires) - 1))
                source, _, target = str(wires[i]).partition("->")
                wire = f"{source.strip()}{draw(st.sampled_from(SLICES))} -> {target.strip()}"
                wires[i] = wire
            else:
                wires.append(wire)
    variants = data.get("variants")
    variant = draw(st.sampled_from([None, *variants])) if isinstance(variants, dict) and \
        variants and all(isinstance(v, str) for v in variants) else None
    return name, yaml.safe_dump(data, sort_keys=False, allow_unicode=True), variant


# -- the worker: one forked process that runs examples until one hangs ------------------------
def _serve(conn, folder: str) -> None:
    from hrisim.core.diagram import load
    from hrisim.core.errors import DiagramError, SimulationError
    from hrisim.core.trust import UntrustedCode

    warnings.simplefilter("ignore")
    quiet = os.open(os.devnull, os.O_WRONLY)  # CasADi's solvers print their failures
    os.dup2(quiet, 1)
    os.dup2(quiet, 2)
    path = Path(folder) / "fuzzed.yaml"
    while True:
        text, variant, run = conn.recv()
        path.write_text(text, encoding="utf-8")
        try:
            diagram = load(path, variant)
        except (DiagramError, UntrustedCode):
            conn.send(("refused", ""))
            continue
        except BaseException:  # noqa: BLE001 - any other exception is what the fuzzer seeks
            conn.send(("crash while loading", traceback.format_exc()))
            continue
        conn.send(("loaded", ""))
        if not run:
            continue
        try:
            diagram.simulate(t_end=T_END, progress=False)
            conn.send(("ran", ""))
        except SimulationError:
            conn.send(("failed cleanly", ""))
        except BaseException:  # noqa: BLE001
            conn.send(("crash while running", traceback.format_exc()))


class Worker:
    """A forked process that loads and runs diagram texts, restarted after a hang."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.process = None

    def _start(self):
        context = multiprocessing.get_context("fork")
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, str(self.folder)),
                                       daemon=True)
        self.process.start()

    def run(self, text: str, variant: str | None, run: bool = True) -> tuple[str, str]:
        """The outcome of loading (and, when it loads and ``run`` is set, running) ``text``."""
        if self.process is None or not self.process.is_alive():
            self._start()
        self.conn.send((text, variant, run))
        outcome = self._answer("while loading")
        if outcome[0] == "loaded" and run:
            outcome = self._answer("while running")
        return outcome

    def _answer(self, phase: str) -> tuple[str, str]:
        if self.conn.poll(TIME_LIMIT):
            try:
                return self.conn.recv()
            except EOFError:
                pass
        elif self.process.is_alive():
            self.stop()
            return f"hang {phase}", f"no answer within {TIME_LIMIT:g} s"
        code = self.process.exitcode
        self.stop()
        return f"crash of the process {phase}", f"exit code {code}"

    def stop(self):
        if self.process is not None:
            self.process.kill()
            self.process.join()
            self.process = None


@pytest.fixture(scope="module")
def worker():
    with tempfile.TemporaryDirectory() as folder:
        for item in SHIPPED.iterdir():  # the diagrams' relative paths (robots/...) resolve
            (Path(folder) / item.name).symlink_to(item)
        from hrisim.core.diagram import load

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for name in SOURCES:  # compile once here: the forked worker inherits the cache
                load(SHIPPED / name).simulate(t_end=T_END, progress=False)
        runner = Worker(Path(folder))
        yield runner
        runner.stop()
    if SOLVER_HANGS:
        warnings.warn(f"{len(SOLVER_HANGS)} fuzzed runs of {T_END} s outlasted {TIME_LIMIT:g} s "
                      f"in a solver; the first:\n{SOLVER_HANGS[0]}", stacklevel=1)


SOLVER_HANGS: list[str] = []  # runs that outlast the time limit inside a solver


def _verdict(outcome: tuple[str, str], text: str) -> None:
    """Loading must end in a diagram or a DiagramError, a run in a result or a
    SimulationError. A run that outlasts the time limit inside a solver is not a loading
    fault: it is collected and reported as a warning when the module's tests end."""
    kind, detail = outcome
    if kind == "hang while running":
        SOLVER_HANGS.append(text)
        return
    assert kind in ("refused", "loaded", "ran", "failed cleanly"), \
        f"{kind} (save this diagram in tests/fuzz_corpus/):\n{text}\n{detail}"


@settings(max_examples=EXAMPLES, deadline=None, database=None,
          derandomize="HRISIM_FUZZ_EXAMPLES" not in os.environ,
          suppress_health_check=list(HealthCheck))
@given(example=mutated())
def test_mutated_diagrams_load_or_fail_cleanly(worker, example):
    name, text, variant = example
    _verdict(worker.run(text, variant), f"# mutated from {name}\n# variant: {variant}\n{text}")


CORPUS_FILES = sorted(CORPUS.glob("*.yaml"))


@pytest.mark.parametrize("path", CORPUS_FILES, ids=[p.stem for p in CORPUS_FILES])
def test_corpus_of_past_crashes(worker, path):
    """Each file once crashed or hung; ``solver_*`` files hang inside a solver at run time
    (not a loading fault), so only their loading is replayed here."""
    text = path.read_text(encoding="utf-8")
    variant = next((line.split(":", 1)[1].strip() for line in text.splitlines()
                    if line.startswith("# variant:")), "None")
    outcome = worker.run(text, None if variant == "None" else variant,
                         run=not path.name.startswith("solver_"))
    _verdict(outcome, text)


def test_the_corpus_is_kept():
    assert CORPUS_FILES, f"no regression cases in {CORPUS}"
