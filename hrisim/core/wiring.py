"""Reading connection strings: ``source.port[i:j] -> target.port[k]``."""

from __future__ import annotations

import re
from dataclasses import dataclass

_END = r"([A-Za-z_][\w.]*)\.([A-Za-z_]\w*)(\[[^\]]*\])?"
_CONNECTION = re.compile(rf"^\s*{_END}\s*->\s*{_END}\s*$")
_SIGNAL = re.compile(rf"^\s*{_END}\s*$")


@dataclass(frozen=True)
class Endpoint:
    """``block.port`` with an optional index selection (0-based, Python slice rules)."""

    block: str
    port: str
    index: str | None = None

    def __str__(self) -> str:
        return f"{self.block}.{self.port}{self.index or ''}"

    def indices(self, size: int) -> list[int]:
        """The selected element indices of a port of ``size`` elements.

        Raises
        ------
        ValueError
            When the selection is malformed or out of range.
        """
        if self.index is None:
            return list(range(size))
        inner = self.index[1:-1].strip()
        if re.fullmatch(r"-?\d+", inner):
            i = int(inner)
            if not -size <= i < size:
                raise ValueError(f"index {i} is out of range for size {size}")
            return [i % size]
        parts = inner.split(":")
        if len(parts) not in (2, 3) or not all(re.fullmatch(r"-?\d*", q.strip()) for q in parts):
            raise ValueError(f"'{self.index}' is not an index or slice like [1] or [0:2]")
        bounds = [int(q) if q.strip() else None for q in parts]
        if len(bounds) == 3 and bounds[2] == 0:
            raise ValueError(f"'{self.index}': the slice step cannot be zero")
        for bound in bounds[:2]:
            if bound is not None and not -size <= bound <= size:
                raise ValueError(f"'{self.index}' is out of range for size {size} "
                                 f"(bounds from {-size} to {size})")
        selected = list(range(size))[slice(*bounds)]
        if not selected:
            raise ValueError(f"'{self.index}' selects nothing from a signal of size {size}")
        return selected


def parse_connection(text: str) -> tuple[Endpoint, Endpoint]:
    """Split ``"a.y[0:2] -> b.u"`` into its two endpoints.

    Raises
    ------
    ValueError
        When ``text`` is not of that form.
    """
    match = _CONNECTION.match(str(text))
    if not match:
        raise ValueError(f"'{text}' is not a connection like 'source.port -> target.port'")
    g = match.groups()
    return Endpoint(g[0], g[1], g[2]), Endpoint(g[3], g[4], g[5])


def parse_signal(text: str) -> Endpoint:
    """Read ``"block.port"`` or ``"block.port[i]"``."""
    match = _SIGNAL.match(str(text))
    if not match:
        raise ValueError(f"'{text}' is not a signal like 'block.port' or 'block.port[0]'")
    return Endpoint(*match.groups())
