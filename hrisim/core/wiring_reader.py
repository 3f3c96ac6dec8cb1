"""Reading the connections and the exported ports of a diagram file."""

from __future__ import annotations

from pathlib import Path

from .errors import did_you_mean
from .loaded import ReadContext, Wire
from .wiring import Endpoint, parse_connection, parse_signal
from .yamlio import line_of


class WiringReader:
    """Reads a file's ``connections:`` into ``Loaded.wires`` and its ``ports:`` into
    ``Loaded.exports_in`` and ``Loaded.exports_out``, names prefixed by the file's place in
    the hierarchy (``arm.``); an exported port is checked against the blocks already built.
    """

    def __init__(self, context: ReadContext):
        self.out = context.out
        self.problem = context.problem

    def read_connections(self, path: Path, prefix: str, data: dict):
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

    def read_ports(self, path: Path, prefix: str, data: dict):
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
