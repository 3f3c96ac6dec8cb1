"""Units of FMU variables: one spelling, and their FMI ``BaseUnit`` exponents.

Units are written as in Modelica and the FMI standard: factors joined by ``.``, exponents
glued to the symbol, one ``/`` before the denominator (in parentheses when it has several
factors): ``N.m``, ``rad/s2``, ``kg.m2``, ``N.m.s/rad``, ``kg/(m.s)``.  hrisim's own spelling
(``N*m``, ``m^2``, ``N*m*s/rad``) is read as well, so plant and diagram FMUs write every
unit the same way.  The SI decomposition of each symbol comes from pint; ``rad`` (and
``deg``) are counted in the ``rad`` exponent, which pint treats as dimensionless.

    value in base units = factor * value in unit,  base unit = kg^a m^b s^c A^d K^e mol^f cd^g rad^h
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from hrisim.core.units import registry

ANGLE_DISPLAY = ("deg", 180.0 / math.pi)
"""Display unit of angles (``rad``): name and factor, display value = factor * value."""

_ANGLES = {"rad": 1.0, "deg": math.pi / 180.0}
_DIMENSIONS = (("[mass]", "kg"), ("[length]", "m"), ("[time]", "s"), ("[current]", "A"),
               ("[temperature]", "K"), ("[substance]", "mol"), ("[luminosity]", "cd"))
_FACTOR = re.compile(r"([A-Za-z]+)(?:\^?(-?\d+))?")


@dataclass(frozen=True)
class BaseUnit:
    """SI exponents (kg, m, s, A, K, mol, cd and rad) and the factor of a unit."""

    exponents: tuple[tuple[str, int], ...]
    factor: float = 1.0

    def xml(self) -> str:
        """The ``<BaseUnit .../>`` element."""
        attrs = "".join(f' {name}="{exp}"' for name, exp in self.exponents)
        if self.factor != 1.0:
            attrs += f' factor="{self.factor!r}"'
        return f"<BaseUnit{attrs}/>"


def _parse(text: str) -> list[tuple[str, int]]:
    """``(symbol, exponent)`` of every factor of a unit, in the order written."""
    parts = text.replace(" ", "").split("/")
    factors = []
    for k, part in enumerate(parts):
        sign = 1 if k == 0 else -1
        part = part[1:-1] if part.startswith("(") and part.endswith(")") else part
        if part == "1" and k == 0:
            continue
        for item in re.split(r"\.|\*(?!\*)", part.replace("**", "^")):
            match = _FACTOR.fullmatch(item)
            if not match:
                raise ValueError(f"unit '{text}': cannot read '{item}' (write e.g. N.m, rad/s2 "
                                 "or N*m*s/rad)")
            factors.append((match[1], sign * int(match[2] or 1)))
    return factors


def _format(factors: list[tuple[str, int]]) -> str:
    merged: dict[str, int] = {}
    for symbol, exp in factors:
        merged[symbol] = merged.get(symbol, 0) + exp

    def join(items):
        return ".".join(s + (str(e) if e != 1 else "") for s, e in items)

    num = join((s, e) for s, e in merged.items() if e > 0) or "1"
    den = [(s, -e) for s, e in merged.items() if e < 0]
    if not den:
        return num
    return f"{num}/{join(den)}" if len(den) == 1 else f"{num}/({join(den)})"


def fmi_unit(text: str) -> str:
    """The unit in FMI spelling: ``fmi_unit("N*m*s/rad") == "N.m.s/rad"``.

    Raises
    ------
    ValueError
        If the unit cannot be read or has a symbol that is not a unit.
    """
    unit = _format(_parse(text))
    base_unit(unit)
    return unit


def per_second(unit: str) -> str:
    """The unit of the time derivative: ``per_second("rad/s") == "rad/s2"``."""
    return _format(_parse(unit) + [("s", -1)])


def base_unit(unit: str) -> BaseUnit:
    """The SI decomposition of ``unit``: ``N.m`` is kg m2 s-2, ``deg`` is rad with factor pi/180.

    Raises
    ------
    ValueError
        If a symbol of the unit is not a unit pint knows.
    """
    import pint

    exponents = dict.fromkeys([name for _, name in _DIMENSIONS] + ["rad"], 0)
    factor = 1.0
    for symbol, exp in _parse(unit):
        if symbol in _ANGLES:
            exponents["rad"] += exp
            factor *= _ANGLES[symbol] ** exp
            continue
        try:
            quantity = registry().Quantity(1.0, symbol).to_base_units()
        except (pint.errors.PintError, AttributeError) as exc:
            raise ValueError(f"unit '{unit}': '{symbol}' is not a unit") from exc
        factor *= float(quantity.magnitude) ** exp
        dims = quantity.dimensionality
        unknown = set(dims) - {dim for dim, _ in _DIMENSIONS}
        if unknown:
            raise ValueError(f"unit '{unit}': '{symbol}' has no SI decomposition")
        for dim, name in _DIMENSIONS:
            exponents[name] += int(round(dims.get(dim, 0) * exp))
    return BaseUnit(tuple((n, e) for n, e in exponents.items() if e), factor)
