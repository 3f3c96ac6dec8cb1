"""Drawing a diagram as a picture (``hrisim graph``): Graphviz when ``dot`` is installed,
otherwise matplotlib with a layered layout. Subsystems are framed; sampled blocks show
their rate."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path


def _label(d, name: str) -> str:
    block = d.blocks[name]
    rate = f"\n@ {1 / block.sampling.period:g} Hz" if block.sampling else ""
    off = " (disabled)" if name in d.disabled else ""
    return f"{name.rsplit('.', 1)[-1]}\n[{block.type_name}]{rate}{off}"


def _edges(d):
    return [(w.src.block, w.dst.block, f"{w.src.port}->{w.dst.port}") for w in d.loaded.wires]


def _layers(d) -> dict[str, int]:
    """Longest-path layers after dropping the edges that close loops."""
    succ = {n: [] for n in d.blocks}
    for a, b, _ in _edges(d):
        succ[a].append(b)
    order, state = [], {}

    def visit(n):
        state[n] = 1
        for m in succ[n]:
            if not state.get(m):
                visit(m)
        state[n] = 2
        order.append(n)

    for n in d.blocks:
        if not state.get(n):
            visit(n)
    rank = {n: i for i, n in enumerate(reversed(order))}
    layer = {n: 0 for n in d.blocks}
    for n in reversed(order):
        for m in succ[n]:
            if rank[m] > rank[n]:
                layer[m] = max(layer[m], layer[n] + 1)
    return layer


def _dot(d, output: Path) -> None:
    lines = ["digraph diagram {", "rankdir=LR; node [shape=box, fontsize=10]; "
             "edge [fontsize=8];"]
    groups: dict[str, list[str]] = {}
    for name in d.blocks:
        groups.setdefault(name.rpartition(".")[0], []).append(name)
    for i, (prefix, names) in enumerate(groups.items()):
        if prefix:
            lines.append(f'subgraph cluster_{i} {{ label="{prefix}"; style=dashed;')
        for n in names:
            label = _label(d, n).replace("\n", "\\n")
            lines.append(f'"{n}" [label="{label}"];')
        if prefix:
            lines.append("}")
    for a, b, text in _edges(d):
        lines.append(f'"{a}" -> "{b}" [label="{text}"];')
    lines.append("}")
    subprocess.run(["dot", f"-T{output.suffix[1:]}", "-o", str(output)],
                   input="\n".join(lines), text=True, check=True, timeout=60)


def _matplotlib(d, output: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch, Rectangle

    layer = _layers(d)
    columns: dict[int, list[str]] = {}
    for name in d.blocks:
        columns.setdefault(layer[name], []).append(name)
    pos = {}
    for col, names in columns.items():
        for row, name in enumerate(names):
            pos[name] = (col * 3.2, -row * 1.6 - 0.8 * (col % 2))
    n_cols, n_rows = len(columns), max(len(v) for v in columns.values())
    fig, ax = plt.subplots(figsize=(max(6, 2.6 * n_cols), max(3, 1.5 * n_rows)), dpi=110)
    w, h = 2.2, 0.95
    for name, (x, y) in pos.items():
        block = d.blocks[name]
        color = "#e8f0fe" if block.sampling is None else "#fdeede"
        if name in d.disabled:
            color = "#dddddd"
        ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.05",
                                    fc=color, ec="#333333", lw=1))
        ax.text(x, y, _label(d, name), ha="center", va="center", fontsize=7)
    for a, b, text in _edges(d):
        (x0, y0), (x1, y1) = pos[a], pos[b]
        back = x1 <= x0
        style = "arc3,rad=0.35" if back else "arc3,rad=0.05"
        ax.annotate("", xy=(x1 - w / 2, y1), xytext=(x0 + w / 2, y0),
                    arrowprops=dict(arrowstyle="->", lw=0.8, color="#555555",
                                    connectionstyle=style))
        ax.text((x0 + x1) / 2 + (0 if not back else 0.4), (y0 + y1) / 2 + 0.12, text,
                fontsize=5.5, color="#444444", ha="center")
    groups: dict[str, list[str]] = {}
    for name in d.blocks:
        prefix = name.rpartition(".")[0]
        if prefix:
            groups.setdefault(prefix, []).append(name)
    for prefix, names in groups.items():
        xs = [pos[n][0] for n in names]
        ys = [pos[n][1] for n in names]
        ax.add_patch(Rectangle((min(xs) - w / 2 - 0.2, min(ys) - h / 2 - 0.25),
                               max(xs) - min(xs) + w + 0.4, max(ys) - min(ys) + h + 0.6,
                               fill=False, ls="--", ec="#3366aa"))
        ax.text(min(xs) - w / 2 - 0.1, max(ys) + h / 2 + 0.15, prefix, fontsize=7,
                color="#3366aa")
    ax.set_title(f"{Path(d.path).name}{' (' + d.variant + ')' if d.variant else ''}",
                 fontsize=9)
    xs = [x for x, _ in pos.values()]
    ys = [y for _, y in pos.values()]
    back = [abs(pos[a][0] - pos[b][0]) for a, b, _ in _edges(d) if pos[b][0] <= pos[a][0]]
    lift = 0.25 * max(back, default=0.0)  # room for the arcs of the loops closing backwards
    ax.set_xlim(min(xs) - w, max(xs) + w)
    ax.set_ylim(min(ys) - h - lift, max(ys) + h + lift)
    ax.set_aspect("equal", adjustable="box")
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(output)
    plt.close(fig)


def draw_diagram(d, output) -> str:
    """Write the picture of diagram ``d`` to ``output`` (.svg or .png); returns the engine."""
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    if shutil.which("dot"):
        _dot(d, output)
        return "graphviz"
    _matplotlib(d, output)
    return "matplotlib"
