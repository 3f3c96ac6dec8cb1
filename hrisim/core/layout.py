"""A layered (Sugiyama) layout of a block diagram with orthogonal wires, in points.

1. Layers: wires that close a loop (found by depth-first search) are set aside as feedback;
   every other block sits one layer right of its furthest-left driver (longest path).
2. Order: a wire spanning several layers gets one dummy slot per layer it crosses; the
   blocks and slots of each layer are sorted by the barycentre of their neighbours in the
   previous (then the next) layer, sweeping both ways a few times.
3. Geometry: a block is a box with its inputs on the left and its outputs on the right, each
   port at its own height; its width fits its name and port names at ``CHAR`` points per
   character. Forward wires run right from the output port to their own vertical channel in
   the gap after the source's layer, through the dummy slots, and into the input port;
   feedback wires go down to their own horizontal channel below every block and back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

CHAR = 4.6  # points per character at the drawing's 7 pt font (a safe upper bound)
LINE = 10.0  # points per text line
PITCH = 12.0  # points between two ports of a block
GAP = 36.0  # points between two layers, before the wire channels
CHANNEL = 6.0  # points between two wire channels
SLOT = 12.0  # height of a dummy slot


@dataclass
class Box:
    """A block: its title lines, port names and, once laid out, its lower-left corner."""

    name: str
    title: list[str]
    inputs: list[str]
    outputs: list[str]
    x: float = 0.0
    y: float = 0.0

    @property
    def width(self) -> float:
        ports = max((len(p) for p in self.inputs), default=0) + \
            max((len(p) for p in self.outputs), default=0)
        return CHAR * max(max(len(t) for t in self.title) + 2, ports + 4)

    @property
    def height(self) -> float:
        return LINE * len(self.title) + PITCH * max(len(self.inputs), len(self.outputs), 1) + 6

    def port(self, name: str, side: str) -> tuple[float, float]:
        """The anchor of port ``name``: on the left edge for inputs, right for outputs."""
        names = self.inputs if side == "in" else self.outputs
        k = names.index(name)
        return (self.x if side == "in" else self.x + self.width,
                self.y + self.height - LINE * len(self.title) - PITCH * (k + 0.5) - 3)


@dataclass
class Link:
    """A wire from ``src`` block's output ``out`` to ``dst`` block's input ``inp``; ``label``
    shows its slices; ``points`` is the routed polyline."""

    src: str
    out: str
    dst: str
    inp: str
    label: str = ""
    feedback: bool = False
    points: list[tuple[float, float]] = field(default_factory=list)


def _feedback(names, links) -> set[int]:
    succ = {n: [] for n in names}
    for i, ln in enumerate(links):
        succ[ln.src].append((ln.dst, i))
    state, back = {}, set()

    def visit(n):
        state[n] = 1
        for m, i in succ[n]:
            if state.get(m) == 1:
                back.add(i)
            elif not state.get(m):
                visit(m)
        state[n] = 2

    for n in names:
        if not state.get(n):
            visit(n)
    return back


def _layers(names, links) -> dict[str, int]:
    layer = {n: 0 for n in names}
    for _ in names:  # longest path on the acyclic part: at most len(names) relaxations
        changed = False
        for ln in links:
            if not ln.feedback and layer[ln.dst] < layer[ln.src] + 1:
                layer[ln.dst] = layer[ln.src] + 1
                changed = True
        if not changed:
            break
    return layer


def _order(names, links, layer) -> tuple[list[list[str]], dict]:
    """Blocks and dummy slots per layer, sorted by barycentres; slot ids are (link, layer)."""
    columns = [[] for _ in range(max(layer.values(), default=0) + 1)]
    for n in names:
        columns[layer[n]].append(n)
    edges = []  # (left node, right node) between adjacent layers
    for i, ln in enumerate(links):
        if ln.feedback:
            continue
        chain = [ln.src] + [(i, k) for k in range(layer[ln.src] + 1, layer[ln.dst])] + [ln.dst]
        for k in range(layer[ln.src] + 1, layer[ln.dst]):
            columns[k].append((i, k))
        edges += list(zip(chain, chain[1:]))
    left = {}
    right = {}
    for a, b in edges:
        right.setdefault(a, []).append(b)
        left.setdefault(b, []).append(a)
    for _ in range(6):
        for cols, nbrs in ((range(1, len(columns)), left),
                           (range(len(columns) - 2, -1, -1), right)):
            for c in cols:
                ref = {n: k for col in columns for k, n in enumerate(col)}
                def bary(n, nbrs=nbrs, ref=ref):
                    around = nbrs.get(n, [])
                    return sum(ref[m] for m in around) / len(around) if around else ref[n]
                columns[c].sort(key=bary)
    return columns, left


def layout(boxes: dict[str, Box], links: list[Link]) -> tuple[float, float]:
    """Place ``boxes`` and route ``links`` in place; returns the drawing's (width, height)."""
    names = list(boxes)
    for i in _feedback(names, links):
        links[i].feedback = True
    layer = _layers(names, links)
    columns, _ = _order(names, links, layer)
    # x: each layer as wide as its widest box; gap g (right of layer g, -1: left margin) has
    # one vertical channel per wire passing it
    def gaps(ln):
        if ln.feedback:
            return [layer[ln.src], layer[ln.dst] - 1]
        return list(range(layer[ln.src], layer[ln.dst]))

    count = {g: 0 for g in range(-1, len(columns))}
    for ln in links:
        for g in gaps(ln):
            count[g] += 1
    x0 = GAP + CHANNEL * (count[-1] + 1)
    xs, widths = [], []
    for c, col in enumerate(columns):
        w = max((boxes[n].width for n in col if n in boxes), default=SLOT)
        xs.append(x0)
        widths.append(w)
        x0 += w + GAP + CHANNEL * (count[c] + 1)
    used = {g: 0 for g in count}

    def channel(g):
        used[g] += 1
        return (xs[g] + widths[g] if g >= 0 else 0.0) + GAP / 2 + CHANNEL * used[g]

    slot_y = {}
    for c, col in enumerate(columns):
        y = 0.0
        for n in col:
            if n in boxes:
                box = boxes[n]
                box.x, box.y = xs[c] + (widths[c] - box.width) / 2, y - box.height
                y -= box.height + 2 * LINE
            else:
                slot_y[n] = y - SLOT / 2
                y -= SLOT + LINE
    low = min((b.y for b in boxes.values()), default=0.0) - 2 * LINE
    for i, ln in enumerate(links):
        start = boxes[ln.src].port(ln.out, "out")
        end = boxes[ln.dst].port(ln.inp, "in")
        if ln.feedback:
            low -= CHANNEL
            out_x, in_x = channel(layer[ln.src]), channel(layer[ln.dst] - 1)
            ln.points = [start, (out_x, start[1]), (out_x, low), (in_x, low), (in_x, end[1]),
                         end]
            continue
        path, y = [start], start[1]
        for g in range(layer[ln.src], layer[ln.dst]):
            x = channel(g)
            y_next = slot_y[(i, g + 1)] if g + 1 < layer[ln.dst] else end[1]
            path += [(x, y), (x, y_next)]
            y = y_next
        ln.points = path + [end]
    right = max([b.x + b.width for b in boxes.values()] + [p[0] for ln in links
                                                         for p in ln.points], default=0.0)
    low = min([b.y for b in boxes.values()] + [p[1] for ln in links for p in ln.points],
              default=0.0)
    return right, -low
