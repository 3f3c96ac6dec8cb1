"""Signals (float vectors) exchanged with an FMU's variables of any numeric FMI type.

Block signals are float64 vectors.  Each FMI type has its own get and set functions, so a
vector of inputs or outputs is split into one `TypedGroup` per type, with a buffer of the
type's C representation allocated once.  Conversions, both ways:

- float types (``Real``, ``Float64``, ``Float32``): the value itself (``Float32`` rounded to
  single precision on the way in);
- integer types (``Integer``, ``Enumeration``, ``Int8`` .. ``UInt64``): an input is rounded to
  the nearest integer (halves to even, as `numpy.rint`) and refused when it is not finite or
  outside the type's range; an output is the integer as a float (exact up to 2**53);
- ``Boolean``: an input is true when it is > 0.5; an output is 1.0 (true) or 0.0 (false).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from hrisim.core.errors import SimulationError


@dataclass(frozen=True)
class FmiType:
    """How one FMI type is stored and which functions get and set it."""

    dtype: type  # the numpy type of the C representation
    kind: str  # "float", "int" or "bool"
    suffix: str  # fmi2Get<suffix>, fmi3Set<suffix>, ...


FMI2_TYPES = {
    "Real": FmiType(np.float64, "float", "Real"),
    "Integer": FmiType(np.int32, "int", "Integer"),
    "Enumeration": FmiType(np.int32, "int", "Integer"),
    "Boolean": FmiType(np.int32, "bool", "Boolean"),
}
FMI3_TYPES = {
    "Float64": FmiType(np.float64, "float", "Float64"),
    "Float32": FmiType(np.float32, "float", "Float32"),
    **{name: FmiType(getattr(np, name.lower()), "int", name)
       for name in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")},
    "Enumeration": FmiType(np.int64, "int", "Int64"),
    "Boolean": FmiType(np.bool_, "bool", "Boolean"),
}


class TypedGroup:
    """The elements of an exchanged vector that share one FMI type.

    Parameters
    ----------
    type_name : str
        The FMI type (a key of `FMI2_TYPES` or `FMI3_TYPES`).
    fmi_type : FmiType
        Its storage.
    references : list of int
        One value reference per variable (an array variable has one for all its elements).
    positions : array of int
        Where the group's elements sit in the exchanged vector, in the FMU's order.
    names : list of str
        The name of each element, for errors.
    continuous : bool
        Whether the variables have continuous variability (else discrete: Model Exchange
        sets them only at events).
    """

    def __init__(self, type_name, fmi_type: FmiType, references, positions, names,
                 continuous=True):
        self.type_name, self.type, self.continuous = type_name, fmi_type, continuous
        self.positions = np.asarray(positions, dtype=np.intp)
        first = int(self.positions[0]) if len(self.positions) else 0
        self.span = slice(first, first + len(self.positions))  # where they sit, if in a row
        if not np.array_equal(self.positions, np.arange(first, self.span.stop)):
            self.span = self.positions
        self.names = names
        self.n_refs, self.n_values = len(references), len(self.positions)
        self.refs = (ctypes.c_uint * max(self.n_refs, 1))(*references)
        self.buffer = np.zeros(max(self.n_values, 1), dtype=fmi_type.dtype)
        self.pointer = self.buffer.ctypes.data_as(
            ctypes.POINTER(np.ctypeslib.as_ctypes_type(fmi_type.dtype)))
        if fmi_type.kind == "int":
            info = np.iinfo(fmi_type.dtype)
            self.bounds = (float(info.min), float(info.max))

    def convert(self, values: np.ndarray) -> np.ndarray:
        """The group's elements of ``values`` (the whole exchanged vector) in its type."""
        mine = values[self.span]
        if self.type.kind == "float":
            return mine.astype(self.type.dtype, copy=False)
        if self.type.kind == "bool":
            return mine > 0.5
        whole = np.rint(mine)
        low, high = self.bounds
        bad = ~((whole >= low) & (whole <= high))  # also catches NaN
        if bad.any():
            k = int(np.argmax(bad))
            raise SimulationError(f"input '{self.names[k]}' = {float(mine[k])!r} cannot be "
                                  f"passed as {self.type_name}: its range is {low:.0f} .. "
                                  f"{high:.0f}")
        return whole

    def share(self, values: np.ndarray) -> None:
        """Use ``values`` itself as the buffer where it can (float64 elements in a row), so
        that :meth:`store` has nothing to do."""
        if self.type.dtype is np.float64 and isinstance(self.span, slice) and self.n_values:
            self.buffer = values[self.span]
            self.pointer = self.buffer.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            self.shared = True

    shared = False

    def store(self, values: np.ndarray) -> None:
        """Convert ``values`` into the buffer."""
        if not self.shared:
            self.buffer[:self.n_values] = self.convert(values)

    def differs(self, values: np.ndarray) -> bool:
        """Whether ``values`` converted differ from the buffer."""
        return not np.array_equal(self.buffer[:self.n_values], self.convert(values))

    def load(self, values: np.ndarray) -> None:
        """Copy the buffer, as floats, into its places in ``values``."""
        values[self.span] = self.buffer[:self.n_values]


def typed_groups(variables, sizes, types: dict[str, FmiType]) -> list[TypedGroup]:
    """``variables`` (with ``sizes`` elements each, laid out one after the other) by type
    and by variability (continuous or not)."""
    by_type: dict[tuple[str, bool], tuple[list, list, list]] = {}
    start = 0
    for v, size in zip(variables, sizes):
        key = (v.type, v.variability == "continuous")
        refs, positions, names = by_type.setdefault(key, ([], [], []))
        refs.append(v.valueReference)
        positions.extend(range(start, start + size))
        names.extend([v.name] if size == 1 else [f"{v.name}[{i + 1}]" for i in range(size)])
        start += size
    return [TypedGroup(name, types[name], *members, continuous=continuous)
            for (name, continuous), members in by_type.items()]
