"""Reading a diagram's ``events:``: threshold crossings of one signal element that stop the run
or set tunable parameters.

Written as ``{signal: robot.x[1], rising: 0.8, action: stop}`` (or ``falling``, ``crossing``;
``action: {set: {pd.Kp: 0}}``; an optional ``name``). Every event is checked when the diagram
is loaded, with the line of the offending key.
"""

from __future__ import annotations

import numpy as np

from .errors import DiagramError, Problem
from .simulate import Event
from .units import UnitError, parse
from .wiring import parse_signal
from .yamlio import line_of

EVENT_KEYS = ("signal", "rising", "falling", "crossing", "action", "name")
EXAMPLE = "write {signal: robot.x[1], rising: 0.8, action: stop}"


class _Bad(ValueError):
    """One problem of an event: ``key`` is the key whose line is reported."""

    def __init__(self, key: str | None, message: str, fix: str = EXAMPLE):
        super().__init__(message)
        self.key, self.fix = key, fix


def read_events(diagram) -> list[Event]:
    """The diagram's events, resolved against its compiled system.

    Raises
    ------
    DiagramError
        Naming the file and line of every event that cannot be used.
    """
    out, problems = [], []
    file = str(diagram.path)
    for i, spec in enumerate(diagram.events):
        try:
            out.append(_event(diagram, spec))
        except _Bad as exc:
            line = line_of(spec, exc.key) if exc.key else line_of(diagram.events, i)
            problems.append(Problem(file, line, f"events[{i}]", str(exc), exc.fix))
    if problems:
        raise DiagramError(problems)
    return out


def _event(diagram, spec: dict) -> Event:
    unknown = [k for k in spec if k not in EVENT_KEYS]
    if unknown:
        raise _Bad(unknown[0], f"unknown event key '{unknown[0]}'",
                   f"use {', '.join(EVENT_KEYS)}")
    if not isinstance(spec.get("signal"), str):
        raise _Bad("signal" if "signal" in spec else None,
                   "an event needs 'signal: block.port[i]' (one element of an output)")
    index = _element(diagram, spec["signal"])
    kinds = [k for k in ("rising", "falling", "crossing") if k in spec]
    if len(kinds) != 1:
        raise _Bad(kinds[-1] if kinds else None,
                   "an event needs exactly one of rising, falling, crossing")
    level = _number(spec[kinds[0]], kinds[0])
    if level.size != 1:
        raise _Bad(kinds[0], f"the level of {kinds[0]} must be one number")
    name = spec.get("name", spec["signal"])
    if not isinstance(name, str):
        raise _Bad("name", "the event's name must be a text", "e.g. name: touchdown")
    action = spec.get("action", "stop")
    sets = _sets(diagram, action) if action != "stop" else []
    return Event(name, index, level.item(), {"rising": 1, "falling": -1, "crossing": 0}
                 [kinds[0]], action == "stop", sets)


def _element(diagram, text: str) -> int:
    """The flat index into the system's outputs of the one element ``text`` names."""
    try:
        end = parse_signal(text)
        block, port = diagram.resolve_signal(f"{end.block}.{end.port}")
        slot = diagram.system.y.slots[(block, port)]
        selected = end.indices(slot.size)
    except (KeyError, ValueError) as exc:
        raise _Bad("signal", str(exc.args[0])) from None
    if len(selected) != 1:
        raise _Bad("signal", f"'{text}' has {len(selected)} elements; an event watches one "
                   "element", f"select one, e.g. {end.block}.{end.port}[0]")
    return slot.start + selected[0]


def _number(value, key: str) -> np.ndarray:
    try:
        return parse(value)
    except UnitError as exc:
        raise _Bad(key, str(exc)) from None


def _sets(diagram, action) -> list:
    """(slice of the parameter vector, value) for ``action: {set: {block.param: value}}``."""
    fix = "write action: stop, or action: {set: {pd.Kp: 0}}"
    if not (isinstance(action, dict) and set(action) == {"set"} and
            isinstance(action["set"], dict)):
        raise _Bad("action", f"unknown event action {action!r}", fix)
    sets = []
    for key, value in action["set"].items():
        name, _, param = str(key).rpartition(".")
        slot = diagram.system.p.slots.get((name, param))
        if slot is None:
            raise _Bad("action", f"'{key}' is not a tunable parameter",
                       "set a numeric parameter of a block, e.g. pd.Kp")
        number = _number(value, "action").reshape(-1)
        width = slot.slice.stop - slot.slice.start
        if number.size not in (1, width):
            raise _Bad("action", f"{key} takes {width} values, not {number.size}",
                       f"give one value or {width}")
        sets.append((slot.slice, number))
    return sets
