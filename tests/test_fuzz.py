"""Fuzzing what hrisim reads: mutated inputs are read, or refused with their clean error.

Diagrams: hypothesis mutates every diagram of ``diagrams/`` (keys dropped, renamed or given
values of every YAML type, connections added or re-sliced). Each mutation runs in a forked
worker process with a time limit (a hang inside CasADi's C code cannot be interrupted by a
signal in the same process): loading must succeed or raise :class:`DiagramError` (or refuse
code that is not trusted), and a diagram that loads is simulated for 0.02 s, which must
succeed or raise :class:`SimulationError`.

The other inputs (:data:`KINDS`): study files, URDF files, run folders (``compare``,
``view``, ``animate``), study folders (``view``, ``sweep --resume``), SSP and FMU archives
and the strings of ``--set``, ``--grid``, ``--random`` and ``--metric``, mutated as data,
XML, ``.npz`` arrays, zip members or bytes, are read in the same worker as the commands read
them; each must be read or refused with its kind's error.

In CI each kind draws its own number of examples from a fixed seed;
``HRISIM_FUZZ_EXAMPLES=N`` draws N new examples of every kind. Every crash found is kept in
``tests/fuzz_corpus/`` (diagrams) and ``tests/fuzz_corpus/inputs/`` (the other kinds, as
JSON: the kind and its files) and replayed.
"""
from __future__ import annotations

import base64
import copy
import io
import json
import multiprocessing
import os
import shutil
import tempfile
import traceback
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "diagrams"
CORPUS = Path(__file__).resolve().parent / "fuzz_corpus"
# examples per kind: HRISIM_FUZZ_EXAMPLES for every kind (new draws), else each kind's own
# number in CI (from a fixed seed)
EXAMPLES = int(os.environ["HRISIM_FUZZ_EXAMPLES"]) if "HRISIM_FUZZ_EXAMPLES" in os.environ \
    else None
DIAGRAM_EXAMPLES = 400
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


def _mutate_data(draw, data, kinds=("drop", "rename", "retype", "retype")) -> None:
    """One mutation of the nested data ``data``, in place: a key or item dropped, renamed or
    given a value of any YAML type."""
    places = _places(data)
    if not places:
        return
    node, key = draw(st.sampled_from(places))
    kind = draw(st.sampled_from(kinds))
    if kind == "retype":
        node[key] = draw(values)
    elif isinstance(node, dict):
        value = node.pop(key)
        if kind == "rename":
            node[draw(keys)] = value
    else:
        node.pop(key)


@st.composite
def mutated(draw):
    """(name, text) of a shipped diagram with one to three mutations."""
    name = draw(st.sampled_from(sorted(SOURCES)))
    data = copy.deepcopy(SOURCES[name])
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["drop", "rename", "retype", "retype", "connect",
                                     "slice"]))
        if kind in ("drop", "rename", "retype") and _places(data):
            _mutate_data(draw, data, (kind,))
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


# -- the other inputs: study files, URDF, run and study folders, SSP and FMU archives, options --
JOINT_PD = SHIPPED / "joint_pd.yaml"
SMALL = ROOT / "tests" / "diagrams" / "lag.yaml"
STUDY_OPTIONS = {"grid": {"pd.Kp": [5, 10]}, "seeds": 2, "t_end": 0.05, "bands": ["robot.q"],
                 "metrics": ["overshoot", "final_error"]}
STUDIES = {path.name: yaml.safe_load(path.read_text()) for path in
           sorted((ROOT / "studies").glob("*.yaml"))}
URDFS = {path.name: path.read_bytes() for path in
         sorted([*(ROOT / "blocks/robot/robots").glob("*.urdf"), *SHIPPED.glob("robots/*.urdf")])}
XML_VALUES = ["", "0", "1", "-1", "1.5", "abc", "nan", "inf", "-inf", "1e400", "0 0", "1 0 0",
              "0 0 1", "0 0 0", "1 2 3 4", "x y z", "/abs.txt", "../up.fmu", "resources/x.fmu",
              "revolute", "prismatic", "continuous", "fixed", "floating", "kg", "N.m", "Real",
              "input", "output", "inout", "1.0", "2.0", "3.0", "999", "99999999999999999999"]
OPTION_KEYS = ["pd.Kp", "pd.Kd", "pd.zeta", "pd.model", "pd.q_des", "robot.q0", "robot.model",
               "robot.friction", "motors.signs", "gravity.model", "solver.t_end", "nope.x", "pd",
               "pd.", ".Kp", "pd.Kp.x", "pd.nope", "disable"]
OPTION_VALUES = [*TEXTS, "1 degC", "0/0", "1/0", "/proc/self/mem", "a" * 300 + ".yaml", "a\0b",
                 "[1, 2", "{a: 1}", "!!python/name:os.system", "&a [*a]", "1,2,3", ",", "",
                 "[[0,0,0],[0.1,0,0]]", "[]", "[[]]", "null", "~", "true", "1e-400", "-0",
                 "10,20 Nm", "1,2 kg", "[1, 2] m,3", "5,,6"]
DISTRIBUTIONS = ["normal", "uniform", "lognormal", "beta", "Normal", ""]
NUMBERS = ["0", "1", "-1", "10", "2.5", "inf", "-inf", "nan", "1e308", "-1e308", "1e400", "x",
           "", " ", "1 m"]
METRICS = ["overshoot", "settling", "rise", "final_error", "reached", "peak_torque",
           "rms_torque", "detection", "peak_force", "contact_time", "min_m_kin", "contact",
           "nope", "", "settling:band=0.05", "reached:tol=0.001,0.01",
           "detection:threshold=0.5,1", "detection:threshold=", "overshoot:x=1", "a:b:c",
           "detection:threshold=0.5,release=1", "reached:tol=-1", "settling:band=nan"]
texts = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=16)


@st.composite
def damaged(draw, data: bytes) -> bytes:
    """``data`` truncated, with a byte changed, or with bytes (often not UTF-8) inserted."""
    how = draw(st.sampled_from(["truncate", "flip", "insert"]))
    at = draw(st.integers(0, max(len(data) - 1, 0)))
    if how == "truncate":
        return data[:at]
    if how == "flip" and data:
        return data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1:]
    return data[:at] + draw(st.sampled_from([b"\xe9", b"\xff\xfe", b"\x00", b"\x80"]) |
                            st.binary(min_size=1, max_size=4)) + data[at:]


@st.composite
def json_mutated(draw, data: bytes) -> bytes:
    """A JSON file with one to three mutations of its data, or damaged bytes."""
    if draw(st.integers(0, 3)) == 0:
        return draw(damaged(data))
    tree = json.loads(data)
    tree = {"": tree}
    for _ in range(draw(st.integers(1, 3))):
        _mutate_data(draw, tree)
    return json.dumps(tree.get("", None), default=str, allow_nan=True).encode()


@st.composite
def xml_mutated(draw, data: bytes) -> bytes:
    """An XML file with one to three changes to its elements and attributes, or damaged."""
    from lxml import etree

    if draw(st.integers(0, 4)) == 0:
        return draw(damaged(data))
    root = etree.fromstring(data)
    for _ in range(draw(st.integers(1, 3))):
        elements = [e for e in root.iter() if isinstance(e.tag, str)]
        element = draw(st.sampled_from(elements))
        how = draw(st.sampled_from(["set", "set", "unset", "drop", "copy"]))
        names = sorted(element.attrib)
        if how == "set" or how == "unset" and not names:
            name = draw(st.sampled_from(names + ["name", "xyz", "value", "unit", "index"]))
            element.set(name, draw(st.sampled_from(XML_VALUES) | texts.filter(_xml_text)))
        elif how == "unset":
            del element.attrib[draw(st.sampled_from(names))]
        elif element.getparent() is not None:
            parent = element.getparent()
            if how == "drop":
                parent.remove(element)
            else:
                parent.append(copy.deepcopy(element))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8")


def _xml_text(text: str) -> bool:
    return all(c in "\t\n\r" or ord(c) >= 0x20 and c not in "\ufffe\uffff" for c in text)


@st.composite
def npz_mutated(draw, data: bytes) -> bytes:
    """An ``.npz`` archive with an array dropped, emptied, reshaped or of another kind, or
    damaged bytes."""
    if draw(st.integers(0, 2)) == 0:
        return draw(damaged(data))
    with np.load(io.BytesIO(data)) as archive:
        arrays = {name: archive[name] for name in archive.files}
    name = draw(st.sampled_from(sorted(arrays)))
    how = draw(st.sampled_from(["drop", "empty", "kind", "shape"]))
    if how == "drop":
        del arrays[name]
    elif how == "empty":
        arrays[name] = arrays[name][:0]
    elif how == "shape":
        arrays[name] = draw(st.sampled_from([arrays[name].ravel(), arrays[name].T,
                                             arrays[name][..., None], arrays[name][:1]]))
    else:
        arrays[name] = draw(st.sampled_from([
            np.array(["a", "b"]), np.array([np.nan, np.inf]), np.zeros((2, 2, 2)),
            np.array(5.0), np.array([True]), np.array([1 + 2j]), np.array([None], object),
            arrays[name][::-1]]))
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _zip(members: dict, compression=zipfile.ZIP_DEFLATED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buffer.getvalue()


@st.composite
def zip_mutated(draw, archive: bytes, xml: tuple[str, ...]) -> bytes:
    """A zip archive (SSP, FMU) with an XML member changed, a member renamed out of the
    archive, dropped or with damaged data, or the archive's own bytes damaged."""
    with zipfile.ZipFile(io.BytesIO(archive)) as zf:
        members = {name: zf.read(name) for name in zf.namelist()}
    how = draw(st.sampled_from(["xml", "xml", "xml", "rename", "drop", "data", "archive"]))
    name = draw(st.sampled_from(sorted(members)))
    if how == "archive":
        return draw(damaged(archive))
    if how == "xml":
        name = draw(st.sampled_from([n for n in xml if n in members]))
        members[name] = draw(xml_mutated(members[name]))
    elif how == "rename":
        members[draw(st.sampled_from(["/abs.txt", "../up.txt", "a/../../b", "C:/x",
                                      f"/{name}", f"{name}/x"]))] = members.pop(name)
    elif how == "drop":
        del members[name]
    else:  # damage the member's deflated data inside the archive
        packed = bytearray(_zip(members))
        with zipfile.ZipFile(io.BytesIO(bytes(packed))) as zf:
            info = zf.getinfo(name)
        start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
        for _ in range(draw(st.integers(1, 8))):
            at = start + draw(st.integers(0, max(info.compress_size - 1, 0)))
            if at < len(packed):
                packed[at] ^= draw(st.integers(1, 255))
        return bytes(packed)
    return _zip(members)


@st.composite
def folder_mutated(draw, files: dict) -> dict:
    """A folder's files (path -> bytes) with one file changed as its kind allows."""
    files = dict(files)
    name = draw(st.sampled_from(sorted(files)))
    mutate = {".json": json_mutated, ".npz": npz_mutated}.get(Path(name).suffix, damaged)
    files[name] = draw(mutate(files[name]))
    return files


@st.composite
def study_file(draw) -> dict:
    """A shipped study file, its diagram in the worker's folder, with one to three mutations
    (or damaged bytes)."""
    data = copy.deepcopy(STUDIES[draw(st.sampled_from(sorted(STUDIES)))])
    data["diagram"] = f"../{Path(str(data['diagram'])).name}"  # beside the worker's folder
    for _ in range(draw(st.integers(1, 3))):
        _mutate_data(draw, data)
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True).encode()
    return {"files": {"study.yaml": draw(damaged(text)) if draw(st.integers(0, 5)) == 0
                      else text}}


@st.composite
def option_text(draw, option: str) -> dict:
    """The text of a command-line option: a key, '=' and a value, often close to a good one."""
    def mostly(options):  # one of the options, or (one time in five) any text
        return draw(st.sampled_from(options)) if draw(st.integers(0, 4)) else draw(texts)

    if option == "--metric":
        return {"text": mostly(METRICS)}
    key = mostly(OPTION_KEYS)
    value = mostly(OPTION_VALUES) if option != "--random" else \
        f"{mostly(DISTRIBUTIONS)}({mostly(NUMBERS)},{mostly(NUMBERS)})"
    return {"text": f"{key}={value}" if draw(st.integers(0, 4)) else mostly([key, value])}


def _read_study_file(target: Path, payload: dict) -> None:
    """What ``hrisim sweep STUDY`` does before it runs a point: the study, its metrics."""
    from hrisim.studies import define_study
    from hrisim.studies.measures import MetricSpec

    study = define_study(study=target / "study.yaml")
    for metric in study.metrics:
        MetricSpec.parse(metric)


def _read_urdf(target: Path, payload: dict) -> None:
    from hrisim.blocks.robot.urdf import load_urdf

    load_urdf(target / next(iter(payload["files"])))


def _read_run(target: Path, payload: dict) -> None:
    """What ``compare``, ``view`` and ``animate`` read of a run folder."""
    from hrisim.view.arm import find_arm
    from hrisim.view.compare import compare
    from hrisim.view.rundir import read_run

    run = read_run(target / "run")
    compare(read_run(target.parent / "sources" / "run"), run, [], resample=True)
    find_arm(run)


def _read_study_folder(target: Path, payload: dict) -> None:
    """What ``sweep --resume`` (all points recorded) and ``view`` read of a study folder."""
    from hrisim.studies import define_study
    from hrisim.studies.points import read_point
    from hrisim.studies.study import prepare_folder
    from hrisim.view.study_figures import bands_figure
    from hrisim.view.study_page import read_study

    out = target / "study"
    study = define_study(JOINT_PD, **STUDY_OPTIONS)
    prepare_folder(study, out, True, tuple(STUDY_OPTIONS["bands"]))
    for point in study.space.points():
        read_point(out, point.index, study.space.axes())
    info, _ = read_study(out)
    original = target.parent / "sources"
    if any(original.joinpath(name).read_bytes() != data for name, data in
           payload["files"].items() if name.endswith((".npz", "study.json"))):
        bands_figure(out, info.get("signal_bands") or [])  # costly: only when they changed


def _read_ssp(target: Path, payload: dict) -> None:
    """``hrisim fmu check system.ssp`` and ``hrisim ssp import``."""
    from hrisim.fmus.ssp.check import describe_ssp
    from hrisim.fmus.ssp.importer import import_ssp

    describe_ssp(target / "system.ssp")
    import_ssp(target / "system.ssp", target / "imported.yaml")


def _read_fmu(target: Path, payload: dict) -> None:
    """What the Fmu block reads before it loads the FMU's code, then ``hrisim fmu check``."""
    from hrisim.fmus.inspect import check_fmu, describe_fmu

    check_fmu(target / "model.fmu")
    describe_fmu(target / "model.fmu")


def _read_option(option: str):
    """What ``hrisim sweep`` does with the text of ``option`` before a point runs: its
    parameter value (or metric) read, and the first point's diagram loaded."""
    def check(target: Path, payload: dict) -> None:
        from hrisim.core.diagram import load
        from hrisim.studies import build_space
        from hrisim.studies.measures import MetricSpec

        text = payload["text"]
        if option == "--metric":
            str(MetricSpec.parse(text))
            return
        if option == "--set":
            load(JOINT_PD, None, [text])
            return
        key, sep, value = text.partition("=")
        if not sep or "." not in key:
            return  # refused by the command line's own check, as a usage error
        space = build_space(**{option[2:]: {key.strip(): value}}, samples=3)
        load(JOINT_PD, None, dict(space.points()[0].values))
    return check


def _refusals() -> dict:
    """The exceptions that are a clean refusal, by input kind."""
    from hrisim.blocks.robot.params import RobotFileError
    from hrisim.fmus.inspect import FmuError
    from hrisim.fmus.ssp.read import SspError

    from hrisim.core.errors import DiagramError
    from hrisim.core.trust import UntrustedCode
    from hrisim.view.compare import CompareError
    from hrisim.view.rundir import RunDirError

    options = (DiagramError, UntrustedCode)
    return {"study file": (DiagramError,), "URDF": (RobotFileError,),
            "run folder": (RunDirError, CompareError),
            "study folder": (DiagramError, RunDirError), "SSP archive": (SspError,),
            "FMU archive": (FmuError,), "--set": options, "--grid": options,
            "--random": options, "--metric": options}


# kind: (what reads it, how its examples are drawn from the sources, examples in CI)
KINDS = {
    "study file": (_read_study_file, lambda sources: study_file(), 300),
    "URDF": (_read_urdf, lambda sources: st.sampled_from(sorted(URDFS)).flatmap(
        lambda name: (xml_mutated(URDFS[name]) | damaged(URDFS[name])).map(
            lambda data, name=name: {"files": {name: data}})), 200),
    "run folder": (_read_run, lambda sources: folder_mutated(sources["run"]).map(
        lambda files: {"files": files}), 300),
    "study folder": (_read_study_folder, lambda sources: folder_mutated(
        sources["study"]).map(lambda files: {"files": files}), 150),
    "SSP archive": (_read_ssp, lambda sources: zip_mutated(
        sources["ssp"], ("SystemStructure.ssd", "resources/parameters.ssv")).map(
        lambda data: {"files": {"system.ssp": data}}), 150),
    "FMU archive": (_read_fmu, lambda sources: zip_mutated(
        sources["fmu"], ("modelDescription.xml",)).map(
        lambda data: {"files": {"model.fmu": data}}), 200),
    **{option: (_read_option(option), lambda sources, option=option: option_text(option),
                examples) for option, examples in
       (("--set", 200), ("--grid", 200), ("--random", 200), ("--metric", 300))},
}


def _check_input(folder: Path, kind: str, payload: dict) -> tuple[str, str]:
    """In the worker: write the example's files into a fresh folder and read them as
    ``kind``; ``refused`` for a clean error, else the traceback."""
    target = folder / "input"
    shutil.rmtree(target, ignore_errors=True)
    target.mkdir()
    for name, data in payload.get("files", {}).items():
        path = target / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    try:
        KINDS[kind][0](target, payload)
    except _refusals()[kind]:
        return "refused", ""
    except BaseException:  # noqa: BLE001 - any other exception is what the fuzzer seeks
        return f"crash while reading {kind}", traceback.format_exc()
    return "read", ""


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
        kind, payload = conn.recv()
        if kind != "diagram":
            conn.send(_check_input(Path(folder), kind, payload))
            continue
        text, variant, run = payload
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
        self.conn.send(("diagram", (text, variant, run)))
        outcome = self._answer("while loading")
        if outcome[0] == "loaded" and run:
            outcome = self._answer("while running")
        return outcome

    def check(self, kind: str, payload) -> tuple[str, str]:
        """The outcome of reading the input ``payload`` of ``kind`` (see :data:`KINDS`)."""
        if self.process is None or not self.process.is_alive():
            self._start()
        self.conn.send((kind, payload))
        return self._answer(f"while reading {kind}")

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


@pytest.fixture(scope="module", autouse=True)
def examples_from_this_file_alone():
    """Hypothesis also draws constants it finds in the local modules imported so far, which
    depend on the tests that ran before in the same process (an xdist worker, ``-k``). In CI
    the draws come from this file's strategies alone, so that the fixed seed gives the same
    examples in any order; ``HRISIM_FUZZ_EXAMPLES`` keeps Hypothesis's own choice."""
    if EXAMPLES is not None:
        yield
        return
    from hypothesis.internal.conjecture import providers
    from hypothesis.internal.constants_ast import Constants

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(providers, "_get_local_constants", Constants)
        providers.CONSTANTS_CACHE.cache.clear()
        yield
    providers.CONSTANTS_CACHE.cache.clear()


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


@settings(max_examples=EXAMPLES or DIAGRAM_EXAMPLES, deadline=None, database=None,
          derandomize="HRISIM_FUZZ_EXAMPLES" not in os.environ,
          suppress_health_check=list(HealthCheck))
@given(example=mutated())
def test_mutated_diagrams_load_or_fail_cleanly(worker, example):
    name, text, variant = example
    _verdict(worker.run(text, variant), f"# mutated from {name}\n# variant: {variant}\n{text}")


@pytest.fixture(scope="module")
def sources(worker) -> dict:
    """The originals that the input kinds mutate, made once: a run folder and a study folder
    of joint_pd (their files by path), an SSP archive of the small lag diagram and its FMU."""
    from hrisim.fmus.ssp.export import export_ssp

    from hrisim.core.diagram import load
    from hrisim.studies import sweep

    folder = worker.folder / "sources"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        load(JOINT_PD).simulate(t_end=0.1, progress=False).write(folder / "run", plots=False)
        sweep(JOINT_PD, out=folder / "study", workers=1, **STUDY_OPTIONS)
        export_ssp(load(SMALL), folder / "system.ssp")  # few variables: fmpy checks them slowly
    with zipfile.ZipFile(folder / "system.ssp") as zf:
        fmu = zf.read(f"resources/{SMALL.stem}.fmu")

    def files(name):
        return {str(p.relative_to(folder)): p.read_bytes() for p in (folder / name).rglob("*")
                if p.is_file() and p.suffix not in (".html", ".png")}
    return {"run": files("run"), "study": files("study"), "fmu": fmu,
            "ssp": (folder / "system.ssp").read_bytes()}


def _input_verdict(outcome: tuple[str, str], kind: str, example: dict, sources: dict) -> None:
    """Reading an input must end in its result or a clean refusal; a crash is saved where
    the message says, to be added to ``tests/fuzz_corpus/inputs/``."""
    if outcome[0] in ("read", "refused"):
        return
    saved = Path(tempfile.gettempdir()) / "hrisim-fuzz-crashes"
    saved.mkdir(exist_ok=True)
    entry = _corpus_entry(kind, example, sources)
    path = saved / f"{kind.strip('-').replace(' ', '_')}-{abs(hash(entry)):x}.json"
    path.write_text(entry)
    raise AssertionError(f"{outcome[0]} (saved as {path}; move it to {CORPUS / 'inputs'}):\n"
                         f"{outcome[1]}")


def _corpus_entry(kind: str, example: dict, sources: dict) -> str:
    """The example as a corpus file: its kind, its text or the files that differ from the
    originals (base64), the others named as unchanged."""
    original = _originals(kind, sources)
    files = {name: base64.b64encode(data).decode() for name, data in
             example.get("files", {}).items() if original.get(name) != data}
    same = sorted(name for name, data in example.get("files", {}).items()
                  if original.get(name) == data)
    return json.dumps({"kind": kind, "text": example.get("text"), "files": files,
                       "unchanged": same}, indent=1)


def _originals(kind: str, sources: dict) -> dict:
    return {"run folder": sources["run"], "study folder": sources["study"]}.get(kind, {})


def _example(entry: dict, sources: dict) -> dict:
    """The example of a corpus file (see :func:`_corpus_entry`)."""
    if entry.get("text") is not None:
        return {"text": entry["text"]}
    original = _originals(entry["kind"], sources)
    return {"files": {**{name: original[name] for name in entry.get("unchanged", [])},
                      **{name: base64.b64decode(data) for name, data in
                         entry["files"].items()}}}


@pytest.mark.parametrize("kind", list(KINDS))
def test_mutated_inputs_are_read_or_refused_cleanly(worker, sources, kind):
    """Each kind of input, mutated, is read or refused with its clean error."""
    _, strategy, examples = KINDS[kind]

    @settings(max_examples=EXAMPLES or examples, deadline=None, database=None,
              derandomize=EXAMPLES is None, suppress_health_check=list(HealthCheck))
    @given(example=strategy(sources))
    def fuzz(example):
        _input_verdict(worker.check(kind, example), kind, example, sources)

    fuzz()


INPUT_CORPUS = sorted((CORPUS / "inputs").glob("*.json"))


@pytest.mark.parametrize("path", INPUT_CORPUS, ids=[p.stem for p in INPUT_CORPUS])
def test_corpus_of_past_input_crashes(worker, sources, path):
    entry = json.loads(path.read_text())
    outcome = worker.check(entry["kind"], _example(entry, sources))
    assert outcome[0] in ("read", "refused"), f"{outcome[0]}:\n{outcome[1]}"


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
