"""Exact sample instants as integer ticks of a common base period (no drift)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np


def as_fraction(seconds: float) -> Fraction:
    """A period in seconds as an exact fraction (1e-3 -> 1/1000)."""
    return Fraction(repr(float(seconds))).limit_denominator(10**9)


def _gcd(a: Fraction, b: Fraction) -> Fraction:
    return Fraction(math.gcd(a.numerator * b.denominator, b.numerator * a.denominator),
                    a.denominator * b.denominator)


class Clock:
    """The tick grid of a diagram: the greatest common divisor of all periods and offsets.

    Instant ``k`` is at ``k * base`` seconds, computed from integers each time, so that the
    10^7-th tick of a 1 kHz clock is still exactly ``10^4`` s.
    """

    def __init__(self, times: list[float]):
        fractions = [as_fraction(t) for t in times if t > 0]
        base = fractions[0] if fractions else Fraction(1)
        for f in fractions[1:]:
            base = _gcd(base, f)
        self.base = base

    def stepped(self, step: float) -> Clock:
        """This grid divided into equal steps of at most ``step``: its base over
        ``ceil(base / step)`` (the base itself when ``step`` is longer), so that every
        instant of the grid stays on a step and no step is shorter than it must be
        (1 ms stepped at 0.3 ms: 0.25 ms, not the 0.1 ms that divides both)."""
        clock = Clock([])
        clock.base = self.base / max(1, math.ceil(self.base / as_fraction(step)))
        return clock

    def ticks(self, seconds: float) -> int:
        """The tick of ``seconds`` (which must lie on the grid)."""
        value = as_fraction(seconds) / self.base
        if value.denominator != 1:
            raise ValueError(f"{seconds} s is not on the {float(self.base)} s tick grid")
        return value.numerator

    def on_grid(self, seconds: float) -> bool:
        return (as_fraction(seconds) / self.base).denominator == 1

    def time(self, tick) -> float | np.ndarray:
        """Seconds at ``tick`` (an int or an integer array)."""
        return np.asarray(tick, dtype=np.int64) * self.base.numerator / self.base.denominator \
            if not isinstance(tick, int) else tick * self.base.numerator / self.base.denominator

    def hits(self, period: float, offset: float, end_tick: int) -> np.ndarray:
        """Ticks at which a block of ``period``/``offset`` samples, up to ``end_tick``."""
        return np.arange(self.ticks(offset), end_tick + 1, self.ticks(period), dtype=np.int64)
