"""State events: a signal crossing a level, located by the solvers that can find crossings.

A solver sees an event only through :meth:`Event.value` (the crossing function ``g``, zero
at the event) and :meth:`RunContext.fire` (what happens when it is found), so another kind of
event (an FMU's event indicator, say) needs only the same two pieces.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Event:
    """A state event: ``signal`` (flat index ``index`` into y) crossing ``level``.

    ``g(t, x) = y[index](t, x) - level``; it fires once, when ``g`` changes sign in
    ``direction`` (+1 rising, -1 falling, 0 either); then the run stops (``stop``) or the
    parameter slices in ``sets`` take their new values.
    """

    name: str
    index: int
    level: float
    direction: int  # +1 rising, -1 falling, 0 either
    stop: bool
    sets: list = field(default_factory=list)  # (p-vector slice, value) pairs

    def value(self, run, t: float, x, z, e) -> float:
        """``g`` at (t, x, z, e) of ``run`` (a :class:`RunContext`)."""
        return run.y(t, x, z, e)[self.index] - self.level

    def apply(self, p: np.ndarray) -> None:
        """Give the parameters in ``p`` the values the event sets (when it does not stop)."""
        if not self.stop:
            for sl, value in self.sets:
                p[sl] = value
