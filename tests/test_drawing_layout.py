"""The picture of a diagram without Graphviz: layered layout properties checked on every
shipped diagram (no two texts overlap, texts stay inside their blocks, ports at distinct
places, wires start and end at their ports and never cross a block they do not touch)."""

from itertools import combinations
from pathlib import Path

import pytest

from hrisim.core.diagram import load
from hrisim.core.drawing import _boxes_and_links, draw_layered
from hrisim.core.layout import layout

DIAGRAMS = sorted((Path(__file__).resolve().parents[1] / "diagrams").glob("*.yaml"))


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def text_overlaps(fig) -> list[tuple[str, str]]:
    """Pairs of texts of ``fig`` whose rendered bounding boxes intersect."""
    renderer = fig.canvas.get_renderer()
    texts = [t for ax in fig.axes for t in ax.texts if t.get_text()]
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts]
    return [(a, b) for (a, ea), (b, eb) in combinations(boxes, 2) if _overlap(ea, eb)]


@pytest.mark.parametrize("path", DIAGRAMS, ids=lambda p: p.stem)
def test_no_two_texts_of_a_shipped_diagram_overlap(path):
    import matplotlib.pyplot as plt

    fig = draw_layered(load(path))
    try:
        assert text_overlaps(fig) == []
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        blocks = [p for p in ax.patches if p.get_fill()]
        assert len(blocks) == len(load(path).blocks)
        inside = 0
        for text in ax.texts:  # a text anchored in a block (its name, type, ports) stays in it
            owner = [p for p in blocks if p.contains_point(ax.transData.transform(
                text.get_position()))]
            if owner:
                inside += 1
                box, extent = owner[0].get_window_extent(renderer), \
                    text.get_window_extent(renderer)
                assert box.x0 <= extent.x0 and extent.x1 <= box.x1 and \
                    box.y0 <= extent.y0 and extent.y1 <= box.y1, text.get_text()
        assert inside >= len(blocks)
    finally:
        plt.close(fig)


def _inside(point, box, pad=0.5) -> bool:
    x, y = point
    return box.x + pad < x < box.x + box.width - pad and box.y + pad < y < box.y + box.height - pad


def _crosses(p, q, box) -> bool:
    """Whether the axis-parallel segment p-q passes through the interior of ``box``."""
    (x0, y0), (x1, y1) = p, q
    if y0 == y1:
        return box.y < y0 < box.y + box.height and min(x0, x1) < box.x + box.width and \
            max(x0, x1) > box.x
    return box.x < x0 < box.x + box.width and min(y0, y1) < box.y + box.height and \
        max(y0, y1) > box.y


@pytest.mark.parametrize("path", DIAGRAMS, ids=lambda p: p.stem)
def test_ports_are_distinct_and_wires_are_routed_around_blocks(path):
    boxes, links = _boxes_and_links(load(path))
    layout(boxes, links)
    for box in boxes.values():
        anchors = [box.port(p, "in") for p in box.inputs] + \
            [box.port(p, "out") for p in box.outputs]
        assert len(set(anchors)) == len(anchors), box.name
        for (x, y), side in zip(anchors, ["in"] * len(box.inputs) + ["out"] * len(box.outputs)):
            assert box.y < y < box.y + box.height
            assert x == (box.x if side == "in" else box.x + box.width)
    for a, b in combinations(boxes.values(), 2):  # blocks never overlap
        assert not (a.x < b.x + b.width and b.x < a.x + a.width and
                    a.y < b.y + b.height and b.y < a.y + a.height), (a.name, b.name)
    for ln in links:
        assert ln.points[0] == boxes[ln.src].port(ln.out, "out")
        assert ln.points[-1] == boxes[ln.dst].port(ln.inp, "in")
        for p, q in zip(ln.points, ln.points[1:]):
            assert p[0] == q[0] or p[1] == q[1], "wires are horizontal or vertical"
            for box in boxes.values():
                assert not _crosses(p, q, box), (ln.src, ln.dst, box.name)
