"""Text views of block types and diagrams (``hrisim blocks``, ``hrisim check``)."""

from __future__ import annotations

import inspect

import numpy as np

from .block import REQUIRED, TableSource
from .registry import block_types


def _default(value) -> str:
    if value is REQUIRED:
        return "(required)"
    if isinstance(value, np.ndarray):
        return np.array2string(value, precision=4)
    return repr(value)


def list_block_types() -> str:
    """One line per block type: name, ports and summary."""
    lines = []
    for name, cls in sorted(block_types().items()):
        lines.append(f"{name:22s} {cls.summary}")
        lines.append(f"{'':22s} params: {', '.join(cls.params) or '-'}")
    return "\n".join(lines)


def describe_block_type(cls) -> str:
    """Docstring, parameters with defaults and units, for ``hrisim blocks NAME``."""
    lines = [f"{cls.type_name}: {cls.summary}", "", inspect.cleandoc(cls.__doc__ or ""), "",
             "parameters:"]
    for key, spec in cls.params.items():
        unit = f" [{spec.unit}]" if spec.unit else ""
        choices = f" one of {', '.join(spec.choices)}" if spec.choices else ""
        lines.append(f"  {key}{unit} = {_default(spec.default)}  ({spec.kind}{choices}) "
                     f"{spec.doc}")
    lines.append(f"symbolic: {'yes' if cls.symbolic else 'no (evaluated numerically)'}")
    return "\n".join(lines)


def describe_diagram(d) -> str:
    """Validation result, connection table, execution order, sample rates, defaults."""
    sys_ = d.system
    lines = [f"{d.path}: valid ({len(d.blocks)} blocks, {len(d.loaded.wires)} connections)"]
    if d.variant:
        lines[0] += f", variant {d.variant}"
    lines += ["", "connections:"]
    width = max((len(str(w.src)) for w in d.loaded.wires), default=10)
    for w in d.loaded.wires:
        size = len(w.src.indices(d.blocks[w.src.block].out_size[w.src.port]))
        lines.append(f"  {w.src!s:{width}s} -> {w.dst!s:30s} size {size}")
    lines += ["", "execution order (outputs):"]
    lines += [f"  {i + 1:3d}. {b}.{p}" for i, (b, p) in enumerate(d.graph.order)]
    lines += ["", "blocks:"]
    for name in d.graph.block_order:
        block = d.blocks[name]
        rate = block.sampling
        kind = (f"discrete, period {rate.period:g} s, offset {rate.offset:g} s" if rate
                else "continuous" if block.d.x0.size else "static")
        flags = [] if block.symbolic else \
            ["table, drawn up front" if isinstance(block, TableSource) else "evaluated in Python"]
        if name in d.disabled:
            flags.append("DISABLED (outputs read 0)")
        lines.append(f"  {name:24s} {block.type_name:20s} {kind}"
                     f"{' [' + ', '.join(flags) + ']' if flags else ''}")
    if d.graph.defaulted:
        lines += ["", "inputs left at their default:"]
        for name, port in d.graph.defaulted:
            default = d.blocks[name].d.inputs[port].default
            lines.append(f"  {name}.{port} = {_default(np.asarray(default))}")
    lines += ["", f"states: {sys_.x.size} continuous, {sys_.z.size} discrete; "
              f"{sys_.p.size} tunable parameter values", f"solver: {vars(d.settings)}"]
    if d.variants:
        lines.append(f"variants: {', '.join(d.variants)}")
    return "\n".join(lines)
