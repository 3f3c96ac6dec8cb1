"""Reading diagram files: blocks, connections, variants, parameter files and subsystems.

The result is a flat list of blocks with hierarchical names (``arm.robot``) and wires between
them; every problem found is collected with its file and line before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .block import Block, ParamError, PortError, check_declaration
from .errors import DiagramError, Problem, did_you_mean
from .registry import block_types, import_module, resolve
from .sections import shaped
from .trust import COMMAND_LINE, Trust, block_code, decide, module_code
from .wiring import Endpoint, parse_connection, parse_signal
from .yamlio import LineDict, YamlInputError, line_of, load_yaml, load_yaml_text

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
MAX_SUBSYSTEM_DEPTH = 16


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
    disabled_places: dict[str, tuple[str, int | None]] = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    solver_places: dict[str, tuple[str, int | None]] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)
    untrusted: list[Problem] = field(default_factory=list)  # code not run: no consent


def parse_override(text: str) -> tuple[str, object]:
    """Read ``block.param=value`` from the command line (the value as YAML, never eval)."""
    key, sep, value = text.partition("=")
    if not sep or "." not in key:
        raise DiagramError([Problem(COMMAND_LINE, None, f"--set {text}",
                                    "expected block.param=value", "e.g. --set pd.Kp=20")])
    try:
        return key.strip(), load_yaml_text(value)
    except yaml.YAMLError:
        return key.strip(), value.strip()  # e.g. '[-60, -30, 20] deg': read by the unit parser


class _Reader:
    """Loads one file (recursively its subsystems) under a name prefix."""

    def __init__(self, out: Loaded, trust: Trust):
        self.out = out
        self.chain: list[Path] = []  # the files being read, outermost first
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
        if not self._enter(path, place):
            return
        try:
            self._read(path, prefix, overrides, variant, place)
        finally:
            self.chain.pop()

    def _enter(self, path: Path, place) -> bool:
        """Refuse a subsystem that includes itself (directly or through others)."""
        resolved = path.resolve()
        if resolved in self.chain:
            names = " -> ".join(p.name for p in self.chain[self.chain.index(resolved):])
            self.problem(place[0], place[1], str(path),
                         f"the diagram includes itself: {names} -> {path.name}",
                         "a subsystem cannot contain the diagram it is part of")
            return False
        if len(self.chain) >= MAX_SUBSYSTEM_DEPTH:
            self.problem(place[0], place[1], str(path),
                         f"subsystems are nested deeper than {MAX_SUBSYSTEM_DEPTH} levels",
                         "flatten the hierarchy")
            return False
        self.chain.append(resolved)
        return True

    def _read(self, path: Path, prefix: str, overrides: dict, variant: str | None,
              place: tuple[str, int | None]) -> None:
        data = self._load(path, place)
        if data is None:
            return
        file = str(path)
        data, problems = shaped(data, file)
        self.out.problems.extend(problems)
        if not prefix:
            self.out.data = data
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
        for name, spec in blocks.items():
            self._block(path, prefix, name, spec, settings.get(name, {}), line_of(blocks, name))
        for name, values in settings.items():
            if name not in blocks and name != "solver":
                where = values.pop("__where__", (file, None))
                self.problem(where[0], where[1], name, f"no block named '{name}'",
                             did_you_mean(name, blocks))
        self._connections(path, prefix, data)
        self._ports(path, prefix, data)

    def _load(self, path: Path, place, what: str = "a diagram file"):
        if not path.is_file():
            self.problem(place[0], place[1], str(path), f"file not found: {path}",
                         "check the path (relative paths start at the including file)")
            return None
        try:
            data = load_yaml(path)
        except YamlInputError as exc:
            self.problem(path, exc.line, "", exc.message, exc.fix)
            return None
        except OSError as exc:
            self.problem(place[0], place[1], str(path), f"cannot read {path}: {exc.strerror}",
                         "check the file's permissions")
            return None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            self.problem(path, mark.line + 1 if mark else None, "YAML",
                         str(getattr(exc, "problem", exc)), "fix the YAML syntax")
            return None
        if data is None:
            self.problem(path, 1, "", f"the file is empty; {what} is a mapping of keys",
                         "start with 'blocks:'" if what == "a diagram file" else
                         "write block: {param: value} per line")
            return None
        if not isinstance(data, dict):
            self.problem(path, 1, "", f"{what} must be a mapping of keys",
                         "start with 'blocks:'" if what == "a diagram file" else
                         "write block: {param: value} per line")
            return None
        return data

    # -- parameters, variants and --set, grouped by block -----------------------------------
    def _settings(self, path: Path, data: dict, overrides: dict, variant: str | None,
                  place: tuple[str, int | None]) -> dict:
        """``overrides`` come from ``place``: the command line, or a Subsystem block."""
        file = str(path)
        grouped: dict[str, dict] = {}

        def put(key, value, where):
            block, _, param = str(key).partition(".")
            if not (block and param):
                self.problem(where[0], where[1], key, f"'{key}' does not name block.param",
                             "write e.g. pd.Kp: 20")
                return
            entry = grouped.setdefault(block, {"__where__": where})
            entry[param] = value
            entry.setdefault("__lines__", {})[param] = where

        for i, include in enumerate(data.get("parameters", [])):
            include_path = path.parent / include
            values = self._load(include_path, (file, line_of(data["parameters"], i)),
                                "a parameter file")
            for block, params in (values or {}).items():
                if not isinstance(params, dict):
                    self.problem(include_path, line_of(values, block), str(block),
                                 f"'{block}' must map parameter names to values",
                                 f"write {block}: {{param: value}}")
                    continue
                for param, value in params.items():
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
                self._variant(variants, variant, file, put)
        places = overrides.get("__places__", {})
        for key, value in overrides.items():
            if not key.startswith("__"):
                put(key, value, places.get(key, place))
        solver = grouped.pop("solver", {})
        solver.pop("__where__", None)
        self.out.solver_places.update(solver.pop("__lines__", {}))
        if not self.out.solver and isinstance(data.get("solver"), dict):
            self.out.solver = dict(data["solver"])
        self.out.solver.update({k: v for k, v in solver.items() if not k.startswith("__")})
        return grouped

    def _variant(self, variants: dict, name: str, file: str, put) -> None:
        chosen = variants[name]
        if chosen is None:
            return
        if not isinstance(chosen, dict):
            self.problem(file, line_of(variants, name), f"variants.{name}",
                         f"variant '{name}' must map block.param to values",
                         f"write {name}: {{pd.Kp: 20, disable: [noise]}}")
            return
        for key, value in chosen.items():
            where = (file, line_of(chosen, key))
            if key != "disable":
                put(key, value, where)
                continue
            names = value if isinstance(value, list) else [value]
            for block in names:
                if not isinstance(block, str):
                    self.problem(*where, f"variants.{name}.disable",
                                 f"{block!r} is not a block name", "write disable: [noise]")
                    continue
                self.out.disabled.add(block)
                self.out.disabled_places[block] = where

    # -- blocks ---------------------------------------------------------------------------
    def _block(self, path: Path, prefix: str, name: str, spec, settings: dict, line):
        file = str(path)
        full = prefix + name
        if not isinstance(spec, dict) or "type" not in spec:
            self.problem(file, line, full, "a block needs a 'type'",
                         f"write '{name}: {{type: Gain, k: 2}}'; see 'hrisim blocks'")
            return
        if not isinstance(spec["type"], str):
            self.problem(file, line_of(spec, "type"), full,
                         f"the type must be a block type's name, not {spec['type']!r}",
                         "e.g. type: Gain; run 'hrisim blocks' for the list of types")
            return
        if any(not isinstance(key, str) for key in spec):
            key = next(k for k in spec if not isinstance(k, str))
            self.problem(file, line_of(spec, key), full, f"{key!r} is not a parameter name",
                         f"see 'hrisim blocks {spec['type']}'")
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
            check_declaration(block)
        except ParamError as exc:
            where = lines.get(exc.param, (file, line))
            self.problem(where[0], where[1], f"{full}.{exc.param}" if exc.param else full,
                         str(exc), exc.fix)
            return
        except PortError as exc:
            self.problem(file, line, f"{full}.{exc.port}", str(exc), exc.fix)
            return
        except (ValueError, TypeError, ArithmeticError, LookupError, MemoryError) as exc:
            # a combination of values the block's own checks did not foresee
            self.problem(file, line, full, f"{cls.type_name} '{full}' cannot be built from "
                         f"its parameters: {exc}", f"see 'hrisim blocks {cls.type_name}'")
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
        inner_overrides["__places__"] = {k: lines[k] for k in values}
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
        for kind in ("inputs", "outputs"):
            section = ports.get(kind) or {}
            if not isinstance(section, dict):
                self.problem(file, line_of(ports, kind), f"ports.{kind}",
                             f"ports.{kind} must be a mapping of names to block.port",
                             f"write {kind}: {{name: block.port}}")
                continue
            for name, targets in section.items():
                place = (file, line_of(section, name))
                many = kind == "inputs" and isinstance(targets, list)
                ends = [self._export(prefix, text, kind, place) for text in
                        (targets if many else [targets])]
                if None in ends or not isinstance(name, str):
                    if not isinstance(name, str):
                        self.problem(*place, f"ports.{kind}", f"{name!r} is not a port name",
                                     "use letters, digits and '_'")
                    continue
                if kind == "inputs":
                    self.out.exports_in[prefix + name] = ends
                else:
                    self.out.exports_out[prefix + name] = ends[0]

    def _export(self, prefix: str, text, kind: str, place) -> Endpoint | None:
        """The inner ``block.port`` an exported port stands for (checked), or None."""
        try:
            end = parse_signal(text) if isinstance(text, str) else None
        except ValueError:
            end = None
        if end is None or end.index is not None:
            self.problem(*place, f"ports.{kind}", f"{text!r} is not block.port",
                         "write name: block.port, e.g. u: err.in1")
            return None
        end = Endpoint(prefix + end.block, end.port)
        block = self.out.blocks.get(end.block)
        exported = self.out.exports_in if kind == "inputs" else self.out.exports_out
        if block is not None:
            ports = getattr(block.d, kind)
            if end.port not in ports:
                self.problem(*place, f"ports.{kind}", f"{block.type_name} '{end.block}' has "
                             f"no {kind[:-1]} '{end.port}'", did_you_mean(end.port, ports))
                return None
        elif end.block in self.out.subsystems:
            if f"{end.block}.{end.port}" not in exported:
                self.problem(*place, f"ports.{kind}", f"Subsystem '{end.block}' exports no "
                             f"{kind[:-1]} '{end.port}'", "export it in the inner file")
                return None
        elif end.block not in self.out.places:
            names = [b[len(prefix):] for b in self.out.places if b.startswith(prefix)]
            self.problem(*place, f"ports.{kind}", f"no block named '{end.block[len(prefix):]}'",
                         did_you_mean(end.block[len(prefix):], names))
            return None
        return end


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
