"""Where a run goes past the rated limits its blocks declare on their ports.

A block may give a port a ``limit`` (:class:`~hrisim.core.block.Port`): the rated bound on
|value| of each element, such as a robot's URDF joint velocity (on its ``qdot`` output) and
effort (on its ``tau`` input). :func:`limit_check` compares the logged signals with them:
an output port's own signal, an input port's through the signals that drive it (a port left
at its default is not checked). A limit whose signal was not logged is listed as unchecked,
never as met. An element whose rated limit is infinite (a URDF joint without ``<limit>``) has
no rated limit: it is listed as unrated, not checked against an invented bound.
"""

from __future__ import annotations

import numpy as np

__all__ = ["limit_check", "limit_text"]


def limit_check(result) -> dict:
    """The rated limits of ``result``'s diagram against its logged signals.

    Returns
    -------
    dict with ``exceeded``: one record per element past its limit (``port``, ``element``,
    ``signal`` that was read, ``limit``, ``unit``, ``peak`` |value|, ``ratio`` peak / limit,
    ``at_s`` the time of the peak, ``time_over_s`` how long |value| was above the limit,
    counted on the log grid);
    ``checked``: the ports compared; ``unchecked``: {port: why}; ``unrated``: {port: the
    elements that declare no rated limit (an infinite one)}.
    """
    d = result.diagram
    out = {"exceeded": [], "checked": [], "unchecked": {}, "unrated": {}}
    for name, block in d.blocks.items():
        if name in d.disabled:
            continue
        for side, ports in (("output", block.d.outputs), ("input", block.d.inputs)):
            for port, spec in ports.items():
                limit = np.asarray(spec.limit, dtype=float) if spec.limit else None
                if limit is None:
                    continue
                key = f"{name}.{port}"
                if not np.all(np.isfinite(limit)):
                    out["unrated"][key] = np.flatnonzero(
                        ~np.isfinite(np.atleast_1d(limit))).tolist()
                if not np.any(np.isfinite(limit)):
                    continue
                values, source = _values(result, name, port, side)
                if values is None:
                    if source:
                        out["unchecked"][key] = source
                    continue
                out["checked"].append(key)
                out["exceeded"] += _excursions(result.time, values, limit, key, source,
                                               spec.unit)
    return out


def _values(result, block: str, port: str, side: str):
    """The logged values at a port (samples x elements) and the signal they come from, or
    (None, why not); (None, None) for an input left at its default."""
    d = result.diagram
    if side == "output":
        key = f"{block}.{port}"
        if key not in result.signals:
            return None, f"{key} is not logged (add it to the diagram's log)"
        return result.signals[key], key
    drivers = d.graph.drivers.get((block, port), [])
    if (block, port) in d.graph.defaulted or not drivers or all(s is None for s in drivers):
        return None, None
    names = sorted({f"{s[0]}.{s[1]}" for s in drivers if s is not None})
    missing = [n for n in names if n not in result.signals]
    if missing or any(s is None for s in drivers):
        why = f"{', '.join(missing)} not logged" if missing else "partly at its default"
        return None, f"{block}.{port} is driven by {', '.join(names)}: {why}"
    columns = [result.signals[f"{b}.{o}"][:, i] for b, o, i in drivers]
    return np.column_stack(columns), ", ".join(names)


def _excursions(time, values, limit, key: str, source: str, unit) -> list[dict]:
    """One record per element of ``values`` whose |value| goes past its limit."""
    values = np.abs(np.asarray(values, dtype=float))
    limit = np.broadcast_to(limit, (values.shape[1],))
    dt = np.diff(time, append=time[-1]) if time.size else time
    found = []
    for i in np.flatnonzero(np.nanmax(values, axis=0, initial=0.0) > limit):
        k = int(np.nanargmax(values[:, i]))
        over = values[:, i] > limit[i]
        found.append({"port": key, "element": int(i), "signal": source, "unit": unit,
                      "limit": float(limit[i]), "peak": float(values[k, i]),
                      "ratio": float(values[k, i] / limit[i]), "at_s": float(time[k]),
                      "time_over_s": float(np.sum(dt[over]))})
    return found


def limit_text(record: dict) -> str:
    """One excursion in words: ``robot.qdot[1] reached 2.97 rad/s, 1.37x its limit ...``."""
    unit = f" {record['unit']}" if record.get("unit") else ""
    return (f"{record['port']}[{record['element']}] reached {record['peak']:.4g}{unit}, "
            f"{record['ratio']:.4f}x its rated limit {record['limit']:.4g}{unit} (at t = "
            f"{record['at_s']:.4g} s; above it for {record['time_over_s']:.3g} s; read from "
            f"{record['signal']})")
