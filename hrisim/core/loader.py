"""Reading diagram files: blocks, connections, variants, parameter files and subsystems.

The result is a flat list of blocks with hierarchical names (``arm.robot``) and wires between
them; every problem found is collected with its file and line before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .block import Block, ParamError, PortError
from .errors import DiagramError, Problem, did_you_mean
from .registry import block_types, import_module, resolve
from .trust import COMMAND_LINE, Trust, block_code, decide, module_code
from .wiring import Endpoint, parse_connection
from .yamlio import LineDict, line_of, load_yaml

TOP_KEYS = {
    "description": "what the diagram shows",
    "imports": "Python modules that register block types",
    "parameters": "parameter files applied before the variant",
    "blocks": "the blocks, by name",
    "connections": "wires 'source.port -> target.port'",
    "ports": "exported inputs and outputs when used as a subsystem",
    "log": "signals to record",
    "plots": "figures to draw",
    "solver": "integration settings",
    "events": "state events (threshold crossings)",
    "variants": "named parameter sets",
}


@dataclass
class Wire:
    """One connection between an output and an input, with where it was written."""

    src: Endpoint
    dst: Endpoint
    file: str
    line: int | None


@dataclass
class Loaded:
    """The flattened content of a diagram file and its subsystems."""

    path: Path
    data: dict
    blocks: dict[str, Block] = field(default_factory=dict)
    places: dict[str, tuple[str, int | None]] = field(default_factory=dict)
    wires: list[Wire] = field(default_factory=list)
    exports_in: dict[str, list[Endpoint]] = field(default_factory=dict)
    exports_out: dict[str, Endpoint] = field(default_factory=dict)
    subsystems: set[str] = field(default_factory=set)
    disabled: set[str] = field(default_factory=set)
    solver: dict = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)
    untrusted: list[Problem] = field(default_factory=list)  # code not run: no consent


def parse_override(text: str) -> tuple[str, object]:
    """Read ``block.param=value`` from the command line (the value as YAML, never eval)."""
    key, sep, value = text.partition("=")
    if not sep or "." not in key:
        raise DiagramError([Problem(COMMAND_LINE, None, f"--set {text}",
                                    "expected block.param=value", "e.g. --set pd.Kp=20")])
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError:
        return key.strip(), value.strip()  # e.g. '[-60, -30, 20] deg': read by the unit parser


class _Reader:
    """Loads one file (recursively its subsystems) under a name prefix."""

    def __init__(self, out: Loaded, trust: Trust):
        self.out = out
        self.trust = trust
        self.refused: dict[str, list[str]] = {}  # file -> imports refused for want of trust

    def consent(self, places, where, code: str | None) -> bool:
        """Whether ``code`` shaped at ``places`` (file, line) may run; a refusal is recorded."""
        refusal = self.trust.refusal(places, where, code)
        if refusal is not None:
            self.out.untrusted.append(refusal)
        return refusal is None

    def problem(self, file, line, where, message, fix=""):
        self.out.problems.append(Problem(str(file), line, where, message, fix))

    # ------------------------------------------------------------------------------------
    def read(self, path: Path, prefix: str, overrides: dict, variant: str | None,
             place: tuple[str, int | None]) -> None:
        data = self._load(path, place)
        if data is None:
            return
        if not prefix:
            self.out.data = data
        file = str(path)
        for key in data:
            if key not in TOP_KEYS:
                self.problem(file, line_of(data, key), key, f"unknown key '{key}'",
                             did_you_mean(key, TOP_KEYS))
        for i, module in enumerate(data.get("imports", []) or []):
            line = line_of(data["imports"], i) or line_of(data, "imports")
            if not self.consent([(file, line)], "imports", module_code(module)):
                self.refused.setdefault(file, []).append(module)
                continue
            try:
                import_module(module, path.parent)
            except ImportError as exc:
                self.problem(file, line_of(data, "imports"), "imports",
                             f"cannot import '{module}': {exc}",
                             "put the module next to the diagram or on PYTHONPATH")
        settings = self._settings(path, data, overrides, variant, place)
        blocks = data.get("blocks") or {}
        if not isinstance(blocks, dict):
            self.problem(file, line_of(data, "blocks"), "blocks", "blocks must be a mapping",
                         "write 'blocks:' then one 'name: {type: ...}' per line")
            blocks = {}
        for name, spec in blocks.items():
            self._block(path, prefix, name, spec, settings.get(name, {}), line_of(blocks, name))
        for name, values in settings.items():
            if name not in blocks and name != "solver":
                where = values.pop("__where__", (file, None))
                self.problem(where[0], where[1], name, f"no block named '{name}'",
                             did_you_mean(name, blocks))
        self._connections(path, prefix, data)
        self._ports(path, prefix, data)

    def _load(self, path: Path, place):
        if not path.is_file():
            self.problem(place[0], place[1], str(path), f"file not found: {path}",
                         "check the path (relative paths start at the including file)")
            return None
        try:
            data = load_yaml(path)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            self.problem(path, mark.line + 1 if mark else None, "YAML",
                         str(getattr(exc, "problem", exc)), "fix the YAML syntax")
            return None
        if not isinstance(data, dict):
            self.problem(path, 1, "", "a diagram file must be a mapping of keys",
                         "start with 'blocks:'")
            return None
        return data

    # -- parameters, variants and --set, grouped by block -----------------------------------
    def _settings(self, path: Path, data: dict, overrides: dict, variant: str | None,
                  place: tuple[str, int | None]) -> dict:
        """``overrides`` come from ``place``: the command line, or a Subsystem block."""
        file = str(path)
        grouped: dict[str, dict] = {}

        def put(key: str, value, where):
            block, _, param = key.partition(".")
            if not param:
                self.problem(where[0], where[1], key, f"'{key}' does not name block.param",
                             "write e.g. pd.Kp: 20")
                return
            entry = grouped.setdefault(block, {"__where__": where})
            entry[param] = value
            entry.setdefault("__lines__", {})[param] = where

        for include in data.get("parameters", []) or []:
            include_path = path.parent / include
            values = self._load(include_path, (file, line_of(data, "parameters")))
            for block, params in (values or {}).items():
                for param, value in (params or {}).items():
                    put(f"{block}.{param}", value, (str(include_path), line_of(params, param)))
        variants = data.get("variants") or {}
        for key in variants:
            if not isinstance(key, str):
                self.problem(file, line_of(variants, key), f"variants.{key}",
                             f"the variant name {key!r} is read by YAML as a {type(key).__name__}",
                             "quote the name, e.g. 'off':")
        if variant is not None and not overrides.get("__variant_done__"):
            if variant not in variants:
                self.problem(COMMAND_LINE, None, f"--variant {variant}",
                             f"no variant '{variant}' in {path.name}",
                             did_you_mean(variant, variants))
            else:
                chosen = variants[variant] or {}
                for key, value in chosen.items():
                    where = (file, line_of(chosen, key))
                    if key == "disable":
                        self.out.disabled.update(value if isinstance(value, list) else [value])
                    else:
                        put(key, value, where)
        for key, value in overrides.items():
            if not key.startswith("__"):
                put(key, value, place)
        solver = grouped.pop("solver", {})
        if not self.out.solver and isinstance(data.get("solver"), dict):
            self.out.solver = dict(data["solver"])
        self.out.solver.update({k: v for k, v in solver.items() if not k.startswith("__")})
        return grouped

    # -- blocks ---------------------------------------------------------------------------
    def _block(self, path: Path, prefix: str, name: str, spec, settings: dict, line):
        file = str(path)
        full = prefix + name
        if not isinstance(spec, dict) or "type" not in spec:
            self.problem(file, line, full, "a block needs a 'type'",
                         f"write '{name}: {{type: Gain, k: 2}}'; see 'hrisim blocks'")
            return
        values = {k: v for k, v in spec.items() if k != "type"}
        lines = {k: (file, line_of(spec, k)) for k in values}
        for key, value in settings.items():
            if not key.startswith("__"):
                values[key] = value
                lines[key] = settings["__lines__"][key]
        self.out.places[full] = (file, line)  # also for a block that fails to build
        if spec["type"] == "Subsystem":
            self.out.subsystems.add(full)
            self._subsystem(path, full, values, lines, line)
            return
        if not self.consent([(file, line_of(spec, "type")), *lines.values()], full,
                            block_code(str(spec["type"]), values, block_types(),
                                       self.refused.get(file, []))):
            return
        try:
            cls = resolve(str(spec["type"]), may_import=True)
        except KeyError as exc:
            self.problem(file, line_of(spec, "type"), full, exc.args[0],
                         "run 'hrisim blocks' for the list of types")
            return
        try:
            block = cls(full, values, base_dir=path.parent)
        except ParamError as exc:
            where = lines.get(exc.param, (file, line))
            self.problem(where[0], where[1], f"{full}.{exc.param}" if exc.param else full,
                         str(exc), exc.fix)
            return
        except PortError as exc:
            self.problem(file, line, f"{full}.{exc.port}", str(exc), exc.fix)
            return
        self.out.blocks[full] = block

    def _subsystem(self, path: Path, full: str, values: dict, lines: dict, line):
        file = str(path)
        target = values.pop("diagram", None)
        if not isinstance(target, str):
            self.problem(file, line, full, "a Subsystem needs 'diagram: file.yaml'",
                         "name the diagram file to use as this block")
            return
        inner_overrides = dict(values)
        if any("." not in k for k in inner_overrides):
            bad = next(k for k in inner_overrides if "." not in k)
            where = lines[bad]
            self.problem(where[0], where[1], f"{full}.{bad}",
                         f"'{bad}' is not 'block.param' of the subsystem",
                         "set inner parameters as inner_block.param: value")
            return
        inner_overrides["__variant_done__"] = True
        self.read(path.parent / target, full + ".", inner_overrides, None, (file, line))

    # -- connections and exported ports ---------------------------------------------------
    def _connections(self, path: Path, prefix: str, data: dict):
        file = str(path)
        connections = data.get("connections") or []
        if not isinstance(connections, list):
            self.problem(file, line_of(data, "connections"), "connections",
                         "connections must be a list", "write one '- a.y -> b.u' per line")
            return
        for i, text in enumerate(connections):
            line = line_of(connections, i)
            try:
                src, dst = parse_connection(text)
            except ValueError as exc:
                self.problem(file, line, "connections", str(exc),
                             "write 'source.port -> target.port', e.g. 'robot.q -> pd.q'")
                continue
            src = Endpoint(prefix + src.block, src.port, src.index)
            dst = Endpoint(prefix + dst.block, dst.port, dst.index)
            self.out.wires.append(Wire(src, dst, file, line))

    def _ports(self, path: Path, prefix: str, data: dict):
        ports = data.get("ports") or {}
        file = str(path)
        for key in ports:
            if key not in ("inputs", "outputs"):
                self.problem(file, line_of(ports, key), f"ports.{key}", f"unknown key '{key}'",
                             "use 'inputs' and 'outputs'")
        for name, targets in (ports.get("inputs") or {}).items():
            targets = targets if isinstance(targets, list) else [targets]
            ends = []
            for text in targets:
                block, _, port = str(text).partition(".")
                ends.append(Endpoint(prefix + block, port))
            self.out.exports_in[prefix + name] = ends
        for name, text in (ports.get("outputs") or {}).items():
            block, _, port = str(text).partition(".")
            self.out.exports_out[prefix + name] = Endpoint(prefix + block, port)


def read_diagram(path: str | Path, variant: str | None = None,
                 overrides: dict | None = None, trust: Trust | bool | None = None) -> Loaded:
    """Read ``path`` and its subsystems; problems are collected in ``Loaded.problems``, code
    that would run without the user's consent (``trust``, see :func:`trust.decide`) in
    ``Loaded.untrusted`` (it is not imported and its blocks are left out)."""
    path = Path(path)
    out = Loaded(path=path, data=LineDict())
    _Reader(out, decide(trust)).read(path, "", dict(overrides or {}), variant, (COMMAND_LINE, None))
    _resolve_exports(out)
    return out


def inner_output(out: Loaded, end: Endpoint) -> Endpoint:
    """Follow exported outputs of (nested) subsystems down to a block's port."""
    for _ in range(100):
        inner = out.exports_out.get(f"{end.block}.{end.port}")
        if inner is None:
            return end
        end = Endpoint(inner.block, inner.port, end.index)
    return end


def _inner_inputs(out: Loaded, end: Endpoint, depth: int = 0) -> list[Endpoint]:
    ends = out.exports_in.get(f"{end.block}.{end.port}")
    if ends is None or depth > 100:
        return [end]
    return [e for inner in ends
            for e in _inner_inputs(out, Endpoint(inner.block, inner.port, end.index), depth + 1)]


def _resolve_exports(out: Loaded) -> None:
    """Rewrite wires that end at a subsystem's exported port to the inner block's port."""
    out.wires = [Wire(inner_output(out, wire.src), dst, wire.file, wire.line)
                 for wire in out.wires for dst in _inner_inputs(out, wire.dst)]
