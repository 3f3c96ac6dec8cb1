"""A study checked before it runs: every value its grid takes, loaded once.

A parameter the diagram does not have, a value of the wrong kind or out of its range, a bad
``t_end`` or ``method``, untrusted code: each would otherwise fail every point it touches,
one run at a time. :func:`preflight` loads the diagram for the study's first point and, for
each grid axis, for the first point where each of its values appears (a load takes about
10 ms once the first is done, so a study of any size is checked in the time of its axes'
values), and checks the solver settings of those runs. Random axes are checked at their
first sample; a combination of values that only fails together still fails its points.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

from ..core.errors import DiagramError, Problem
from ..core.trust import Trust

if TYPE_CHECKING:
    from .study import Study


def preflight(study: Study, trusted: Trust) -> None:
    """Raise DiagramError (or UntrustedCode) for the first point of ``study`` that cannot
    run as set, naming the point; nothing is run or written."""
    from ..core.diagram import load

    params = study.space.parameter_points() or [{}]
    for index in _points_to_load(study, params):
        values = params[index]
        try:
            d = load(study.diagram, study.variant, {**study.sets, **values}, trust=trusted)
            d.settings_for(study.t_end, study.method)
        except DiagramError as exc:
            at = ", ".join(f"{k}={_text(v)}" for k, v in values.items())
            raise DiagramError([Problem(p.file, p.line, p.where, p.message + (
                f" (with the study's {at})" if at else ""), p.fix)
                for p in exc.problems]) from exc


def _points_to_load(study: Study, params: list[dict]) -> list[int]:
    """The first parameter point, and the first where each value of each grid axis appears."""
    axes = [k for group in study.space.groups for k in group]
    seen, chosen = set(), [0]
    for index, values in enumerate(params):
        for axis in axes:
            key = (axis, _text(values[axis]))
            if key not in seen:
                seen.add(key)
                chosen.append(index)
    return sorted(set(chosen))


def _text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value, default=str)
