"""The HTML page of ``hrisim reproduce``: a summary of where the simulation agrees with the
report and where it does not, then one section per figure with its claims, figures of merit,
picture, diagram and links to its YAML and signals."""

from __future__ import annotations

from ..core.html import TABLE_STYLE, document, esc, table
from .claims import Verdict
from .contact import contact_section, panda_contact_section, panda_saturated_section
from .format import format_merit, number

STYLE = (TABLE_STYLE + "body{max-width:1150px;margin:auto;line-height:1.35}img{max-width:100%}"
         ".ok{color:#176317}.differs{color:#a30000;font-weight:bold}"
         ".flag{background:#ffe1e1;border:1px solid #a30000;padding:1px 5px;border-radius:3px}"
         ".doubt{color:#7a5200}.open{background:#fff3d6;border:1px solid #7a5200;"
         "padding:1px 5px;border-radius:3px}"
         "div.diagram{overflow-x:auto}img.diagram{max-width:none;border:1px solid #ddd}"
         ".row{display:flex;gap:1.5em;align-items:flex-start;flex-wrap:wrap}"
         "figure.arm{margin:0;font-size:12px;color:#444}figure.arm img{border:1px solid #ddd}")
DEFINITIONS = (
    "<h2>How the figures of merit are defined</h2><ul>"
    "<li><b>overshoot</b> of an axis (joint q1, q2, ..., or TCP x, y): the largest excursion "
    "past its target on the side opposite to where it started, max(0, max_t -sign(e_i(0)) "
    "e_i(t)), in units and in % of <b>the size of the move</b> |e(0)|, the Euclidean norm of "
    "the initial error (the distance from the start to the target). An axis that moves "
    "little in a large move is not magnified by its own small start error. The largest "
    "overshoot is the largest of those percentages.</li>"
    "<li><b>passes of the target</b>: how often an axis's error changes sign by more than "
    "2 % of the move either way (0: approaches without passing, 1: passes once and comes "
    "back, 2 or more: rings).</li>"
    "<li><b>design model</b> of a joint PD: the report's eq. 3 at the start q_i with the "
    "plant's viscous friction f, M(q_i) e'' + (Kd + f) e' + Kp e = 0; an oscillating mode is "
    "a complex pole pair, whose damping ratio -Re(s)/|s| is below 1. <i>Critically "
    "damped</i> and <i>without ringing</i> are checked alike wherever they are said: no "
    "oscillating mode and no joint passing its target twice; <i>overdamped</i> adds not "
    "settled within 5 s; <i>underdamped</i> is an oscillating mode and a joint passing its "
    "target at least twice.</li>"
    "<li><b>settling time (2 % band)</b>: the time from which max_i |e_i(t)| stays below 2 % "
    "of max_i |e_i(0)| until the end; <i>not settled</i> when it is outside at the end.</li>"
    "<li><b>largest error over the last 1 s</b>: max_i |e_i(t)| for t in the last second, in "
    "% of max_i |e_i(0)|. Below 2 % the response has settled (a free fall's target is the "
    "arm hanging straight down, q = [-90, 0, 0] deg).</li>"
    "<li><b>detection</b>: the residual crosses a threshold of half the contact torque on any "
    "joint; the delay is counted from the contact, false alarms are crossings before it. A "
    "detector that is still tripped by a false alarm when the contact starts has no delay: "
    "a claim on it cannot be checked.</li>"
    "<li><b>rise time of the residual</b>: 10 % to 90 % of the way to the true contact torque "
    "after the contact (ln 9 / K_I for the observer's first-order lag, eq. 27), measured on "
    "the same diagram without noise (noise would hide a fast rise); the noise is the "
    "residual's standard deviation before the contact, with the noise on.</li>"
    "<li><b>fast</b> means settled within 2 % in 5 s, half of the 10 s run.</li>"
    "<li>A value is rounded as its unit is (deg to 0.001, mm to 0.1, s to 0.001, ...) "
    "everywhere on the page; one too small for that is written with two digits "
    "(8.4e-13).</li></ul>")


CSS = {"agrees": "ok", "differs": "differs", "cannot check": "doubt"}


def _verdict(v: dict) -> str:
    verdict = Verdict(**v)
    return f"<li class='{CSS[verdict.state]}'>{esc(verdict.text())}</li>"


def _states(row: dict) -> list[str]:
    return [Verdict(**c).state for c in row["claims"]]


def _flag(row: dict) -> str:
    states = _states(row)
    failed, open_ = states.count("differs"), states.count("cannot check")
    parts = []
    if failed:
        parts.append(f"<span class='flag'>differs ({failed} of {len(states)})</span>")
    if open_:
        parts.append(f"<span class='open'>cannot check ({open_} of {len(states)})</span>")
    return " ".join(parts) or "<span class='ok'>agrees</span>"


def _summary_table(rows: list[dict], heading: str = "<h2>Report against simulation</h2>",
                   first: str = "figure", says: str = "the report says") -> list[str]:
    parts = [f"{heading}<table><tr><th>{first}</th><th>scenario</th><th>{says}</th>"
             "<th>checked</th></tr>"]
    for row in rows:
        variant = f" ({esc(row['variant'])})" if row["variant"] else ""
        parts.append(f"<tr><td><a href='#fig{row['figure']}'>{row['figure']}</a></td>"
                     f"<td>{esc(row['title'])}<br><small>{esc(row['diagram'])}{variant}"
                     f"</small></td><td>&ldquo;{esc(row['report_says'])}&rdquo;</td>"
                     f"<td>{_flag(row)}</td></tr>")
    parts.append("</table>")
    return parts


def _animation(path: str | None, caption: str) -> str:
    """The arm's animation (a small GIF) with its caption; nothing without one."""
    if not path:
        return ""
    return (f"<figure class=arm><img src='{esc(path)}' alt='{esc(caption)}'>"
            f"<figcaption>{esc(caption)}</figcaption></figure>")


def _rated_limits(limits: dict | None) -> str:
    """The run's excursions past the robot's rated joint limits, and what was not checked;
    nothing for a robot without rated limits."""
    if not limits:
        return ""
    found = "".join(f"<li>{esc(text)}</li>" for text in limits["exceeded"])
    unchecked = "; ".join(limits["unchecked"])
    return ((f"<p class='doubt'><b>Past the robot's rated limits:</b></p><ul>{found}</ul>"
             if found else "") +
            (f"<p class='doubt'>Rated limits not checked: {esc(unchecked)}</p>"
             if unchecked else ""))


def _section(row: dict, says: str = "The report says:", kind: str = "Figure") -> str:
    files = row["files"]
    variant = f" --variant {esc(row['variant'])}" if row["variant"] else ""
    params = ", ".join(f"{esc(k)}: {esc(v)}" for k, v in row["parameters"].items())
    claims = "".join(_verdict(c) for c in row["claims"])
    merits = "".join(f"<li>{esc(format_merit(k, v))}</li>" for k, v in row["merits"].items())
    notes = "".join(f"<li>{esc(n)}</li>" for n in row["observations"])
    doubt = ("<p class='doubt'><b>How the claim is read, and what the simulation cannot "
             f"settle:</b> {esc(row['doubt'])}</p>") if row.get("doubt") else ""
    doubt += _rated_limits(row.get("rated_limits"))
    return (f"<h2 id='fig{row['figure']}'>{kind} {row['figure']}: {esc(row['title'])} "
            f"{_flag(row)}</h2>"
            f"<p><b>{esc(says)}</b> &ldquo;{esc(row['report_says'])}&rdquo;</p>"
            f"<p><b>Checked against the simulation:</b></p><ul>{claims}</ul>{doubt}"
            f"<img src='{row['image']}' alt='figure {row['figure']}'>"
            f"<div class=row><div><p><b>Figures of merit:</b></p><ul>{merits}{notes}</ul>"
            f"</div>{_animation(files.get('animation'), 'the arm, from its logged q')}</div>"
            f"<p><code>hrisim run diagrams/{esc(row['diagram'])}{variant}</code> "
            f"({esc(row['method'])}, {row['run_time_s']} s); parameters: "
            f"{params or 'as in the file'}. "
            f"<a href='{files['yaml']}'>diagram YAML</a> &middot; "
            f"<a href='{files['signals']}'>signals (CSV)</a></p>"
            f"<p><b>Diagram:</b></p>"
            f"<div class='diagram'><img class='diagram' src='{files['picture']}' "
            f"alt='diagram {esc(row['diagram'])}'></div>")


REACTION_COLUMNS = {"strategy": ("reaction", None),
                    "peak_force_N": ("largest contact force (N)", 2),
                    "final_force_N": ("final contact force (N)", 2),
                    "contact_duration_s": ("time in contact (s)", 3),
                    "detection_after_contact_s": ("detected, after the contact starts (s)", 3)}


def _reactions(reactions: dict, heading: str = "Collision reactions (report 2.7.6)"
               ) -> list[str]:
    def text(key, value) -> str:
        places = REACTION_COLUMNS[key][1]
        if value is None:
            return "never detected"
        return number(value, places) if places is not None else str(value)

    header = [REACTION_COLUMNS[k][0] for k in reactions["rows"][0]]
    rows = [[text(k, v) for k, v in row.items()] for row in reactions["rows"]]
    parts = [f"<h2>{esc(heading)}</h2>{table(header, rows)}"
             f"<img src='{reactions['image']}' alt='collision reactions'>"]
    animations = reactions.get("animations") or {}
    parts.append("<div class=row>" + "".join(_animation(path, f"{strategy}: the arm and the "
                                                        "wall, with the contact force")
                                             for strategy, path in animations.items())
                 + "</div>")
    return parts


def page(summary: dict) -> str:
    """The whole ``index.html`` from the summary that ``reproduce`` writes to summary.json."""
    rows = summary["figures"]
    differing = [r["figure"] for r in rows if "differs" in _states(r)]
    unchecked = [r["figure"] for r in rows if "cannot check" in _states(r)]
    doubts = [r["figure"] for r in rows if r.get("doubt")]
    parts = ["<h1>Programming and control for human robot interaction: section 3</h1>",
             f"<p>{len(rows)} runs in {summary['total_time_s']} s. The simulation differs from "
             f"what the report says in {len(differing)} figure(s): "
             f"{', '.join(differing) or 'none'}; "
             + (f"a claim cannot be checked on the run in {len(unchecked)} figure(s): "
                f"{', '.join(unchecked)}" if unchecked else "every claim could be checked")
             + ". How a claim is read and what "
             f"the simulation cannot settle is said under the claims of figures "
             f"{', '.join(doubts) or 'none'}.</p>"]
    parts += _summary_table(rows)
    parts.append(DEFINITIONS)
    parts += [_section(row) for row in rows]
    if summary.get("reactions"):
        parts += _reactions(summary["reactions"])
    if summary.get("contact_safety"):
        parts += contact_section(summary["contact_safety"])
    if summary.get("beyond"):
        parts += _beyond(summary["beyond"])
    return document("hrisim: report scenarios", "\n".join(parts), STYLE)


def _beyond(beyond: dict) -> list[str]:
    """The "Beyond the report" part: the methods on the Panda and the UR5."""
    rows = beyond["scenarios"]
    heading = ("<h1 id='beyond'>Beyond the report: 7- and 6-joint arms</h1>"
               f"<p>The report's methods in 3-D on the Franka Emika Panda and the UR5 "
               f"({len(rows)} runs and the reactions in {beyond['total_time_s']} s). Each "
               "run is checked against what it is meant to show.</p>")
    parts = _summary_table(rows, heading, "run", "shows")
    parts += [_section(row, "Shows:", "Run") for row in rows]
    parts += _reactions(beyond["reactions"], "Panda collision reactions")
    if beyond.get("contact_safety"):
        parts += panda_contact_section(beyond["contact_safety"])
    if beyond.get("contact_safety_saturated"):
        parts += panda_saturated_section(beyond["contact_safety_saturated"],
                                         beyond.get("contact_safety"))
    return parts
