"""``view.html``: one self-contained page of interactive plots of one or more runs.

Plotly draws the plots (its JavaScript inlined, so the page needs no network): one panel
per signal on a shared time axis, every run overlaid (run 1 solid, the others dashed), the
legend grouped by signal name so one click shows or hides a signal; with several runs, a
second figure shows each run's difference from run 1. When the first run logs an arm's ``q``,
its animation comes first, and its time slider moves a cursor across the plots. Each run's
manifest and the picture of its diagram sit beside the plots; a run whose signals passed
the rated limits of its ports (a robot's joint speed or torque) is flagged above them. Long
runs are thinned with the min/max envelope of :mod:`.decimate`.
"""

from __future__ import annotations

import json

import numpy as np

from ..core.html import document, esc
from ..core.limits import limit_text
from .arm import find_arm
from .arm_figure import CURSOR_SCRIPT, arm_figure
from .compare import CompareError, compare
from .decimate import MAX_BUCKETS, envelope
from .diagram_picture import diagram_picture
from .rundir import Run, RunDirError

_DASHES = ("solid", "dash", "dot", "dashdot", "longdash")
_MANIFEST_KEYS = ("status", "diagram", "variant", "overrides", "disabled", "seeds",
                  "git_revision", "finished_at", "wall_time_s")


def _signal_names(runs: list[Run]) -> list[str]:
    names: list[str] = []
    for run in runs:
        names += [name for name in run.signals if name not in names]
    return names


def _columns(run: Run) -> dict[str, slice]:
    """Where each signal sits among the columns of all of a run's signals side by side."""
    ends = np.cumsum([v.shape[1] for v in run.signals.values()])
    return {name: slice(end - v.shape[1], end)
            for (name, v), end in zip(run.signals.items(), ends)}


def _unit_title(name: str, runs: list[Run]) -> str:
    unit = next((run.display(name)[1] for run in runs if run.display(name)[1]), None)
    return f"{name} ({unit})" if unit else name


def _figure(panels: list[tuple[str, str, list[tuple[str, str, np.ndarray, np.ndarray]]]],
            title: str):
    """Subplots, one per ``(group, title, traces)``; a trace is ``(name, dash, t, y)``."""
    from plotly.colors import qualitative
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=len(panels), cols=1, shared_xaxes=True, vertical_spacing=0.04,
                        subplot_titles=[p[1] for p in panels])
    for row, (group, _, traces) in enumerate(panels, start=1):
        for name, dash, t, y in traces:
            for i in range(y.shape[1]):
                fig.add_scatter(x=t, y=y[:, i], row=row, col=1, mode="lines",
                                name=f"{group}[{i}]{name}", legendgroup=group,
                                legendgrouptitle_text=group,
                                line={"dash": dash, "color": qualitative.D3[i % 10]})
    fig.update_layout(title=title, height=max(320, 230 * len(panels)), hovermode="x unified",
                      template="plotly_white", legend={"groupclick": "togglegroup"},
                      margin={"l": 60, "r": 20, "t": 60, "b": 40})
    fig.update_xaxes(title_text="time (s)", row=len(panels), col=1)
    return fig


def _signals_figure(runs: list[Run]):
    decimated = [envelope(run.time, np.column_stack(list(run.signals.values())))
                 for run in runs]
    panels = []
    for name in _signal_names(runs):
        traces = []
        for k, (run, (t, y)) in enumerate(zip(runs, decimated)):
            if name in run.signals:
                label = f" · {run.label}" if len(runs) > 1 else ""
                traces.append((label, _DASHES[k % len(_DASHES)], t,
                               y[:, _columns(run)[name]] * run.display(name)[0]))
        panels.append((name, _unit_title(name, runs), traces))
    return _figure(panels, "Signals"), [len(t) for t, _ in decimated]


def _difference_figure(runs: list[Run]):
    """Each run minus run 1 on their common (or union, interpolated) grid."""
    panels: dict[str, list] = {}
    notes = []
    for k, run in enumerate(runs[1:], start=1):
        shared = [n for n in runs[0].signals if n in run.signals]
        try:
            result = compare(runs[0], run, shared, resample=True)
        except CompareError as exc:
            notes.append(f"{run.label} − {runs[0].label}: not shown ({exc})")
            continue
        for d in result.differences:
            t, y = envelope(result.time, (result.b[d.name] - result.a[d.name])
                            * runs[0].display(d.name)[0])
            panels.setdefault(d.name, []).append(
                (f" · {run.label} − {runs[0].label}", _DASHES[(k - 1) % len(_DASHES)], t, y))
        if result.resampled:
            notes.append(f"{run.label} − {runs[0].label}: on the union grid, linear "
                         "interpolation")
    if not panels:
        return None, notes
    rows = [(name, "Δ " + _unit_title(name, runs), traces) for name, traces in panels.items()]
    return _figure(rows, f"Differences from {runs[0].label}"), notes


def manifest_value(key: str, value) -> str:
    """A manifest entry as a reader wants it: seconds with their unit and 3 significant
    digits (``wall_time_s`` 0.16345 -> "0.163 s"), numbers in 4, a mapping as
    ``key=value`` pairs, a list in brackets, text as it is."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (int, float)):
        return f"{value:.3g} s" if key.endswith("_s") else f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}={manifest_value(k, v)}" for k, v in value.items())
    if isinstance(value, list):
        return "[" + ", ".join(manifest_value(key, v) for v in value) + "]"
    return str(value)


def _manifest_html(run: Run) -> str:
    rows = "".join(f"<tr><th>{esc(key)}</th>"
                   f"<td>{esc(manifest_value(key, value))}"
                   "</td></tr>" for key in _MANIFEST_KEYS
                   if (value := run.manifest.get(key)) not in (None, {}, []))
    full = esc(json.dumps(run.manifest, indent=2))
    uri, caption = diagram_picture(run)
    picture = (f"<figure style='overflow-x:auto'><img src='{uri}' alt='the diagram'>"
               f"<figcaption>{esc(caption)}</figcaption></figure>" if uri
               else f"<p class=note>{esc(caption)}</p>")
    return (f"<section><h3>{esc(run.label)}</h3><p><code>{esc(str(run.path))}"
            f"</code> · {len(run.time)} samples</p>{picture}<table>{rows}</table>"
            f"<details><summary>manifest.json (parameters, solver, versions)</summary>"
            f"<pre>{full}</pre></details></section>")


def _limits_html(run: Run) -> str:
    """The rated limits the run went past (from its manifest), as a warning; what it could not
    check; nothing for a run within them or one whose manifest predates the check."""
    limits = run.manifest.get("limits") or {}
    items = [limit_text(r) for r in limits.get("exceeded", [])]
    items += [f"the rated limit of {port} is not checked: {why}"
              for port, why in (limits.get("unchecked") or {}).items()]
    if not items:
        return ""
    head = (f"{run.label}: past the rated limits of its ports" if limits.get("exceeded")
            else f"{run.label}: rated limits not checked")
    return (f"<div class=warn><b>{esc(head)}</b><ul>"
            + "".join(f"<li>{esc(i)}</li>" for i in items) + "</ul></div>")


def _decimation_note(runs: list[Run], shown: list[int]) -> str:
    if all(len(run.time) == n for run, n in zip(runs, shown)):
        return (f"<p class=note>Every logged sample is shown (runs of more than "
                f"{2 * MAX_BUCKETS} samples are drawn as a min/max envelope).</p>")
    parts = [f"{esc(run.label)}: {len(run.time)} samples → {n} points per trace"
             for run, n in zip(runs, shown)]
    return (f"<p class=note>Runs of more than {2 * MAX_BUCKETS} samples are shown decimated: "
            f"each of {MAX_BUCKETS} buckets keeps its minimum and maximum in the order they "
            "occur (a min/max envelope, so spikes survive), as float32 on one time axis "
            "shared by all traces of a run. Use <code>signals.npz</code> for the full data. "
            + "; ".join(parts) + ".</p>")


_STYLE = """body{margin:1em}
main{display:grid;grid-template-columns:minmax(0,1fr) 24em;gap:1.5em}
aside{font-size:85%;overflow-x:auto}aside td{word-break:break-all}
aside table{border-collapse:collapse}aside th,aside td{text-align:left;vertical-align:top;
padding:2px 6px;border-bottom:1px solid #ddd}pre{white-space:pre-wrap}
.warn{background:#fff3cd;border:1px solid #e0b000;padding:.3em .8em;margin:.5em 0}"""


def plots_html(figures: dict) -> str:
    """The figures as ``<div id=NAME>`` elements, plotly.js inlined once before the first;
    an animation waits for its play button."""
    config = {"displaylogo": False, "responsive": True}
    return "".join(fig.to_html(full_html=False, include_plotlyjs=(i == 0), config=config,
                               div_id=name, auto_play=False)
                   for i, (name, fig) in enumerate(figures.items()))


def view_html(runs: list[Run]) -> str:
    """The whole page as one HTML string (plotly.js inlined once)."""
    signals, shown = _signals_figure(runs)
    figures = {"signals": signals}
    notes: list[str] = []
    if len(runs) > 1:
        difference, notes = _difference_figure(runs)
        figures.update({"differences": difference} if difference is not None else {})
    try:
        figures = {"arm": arm_figure(find_arm(runs[0]), runs[0].time), **figures}
    except RunDirError as exc:
        notes.append(f"no arm animation: {exc}")
    plots = plots_html(figures)
    plots += CURSOR_SCRIPT.replace("CURSOR_TARGETS", json.dumps(["signals", "differences"]))
    title = " vs ".join(run.label for run in runs)
    note_html = "".join(map(_limits_html, runs))
    note_html += "".join(f"<p class=note>{esc(n)}</p>" for n in notes)
    return document(title, f"<h1>{esc(title)}</h1>{_decimation_note(runs, shown)}{note_html}"
                    f"<main><div class=plots>{plots}</div><aside><h2>Manifest</h2>"
                    f"{''.join(map(_manifest_html, runs))}</aside></main>", _STYLE)
