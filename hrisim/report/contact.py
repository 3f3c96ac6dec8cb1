"""The power-and-force-limiting tables of ``hrisim reproduce``: each collision reaction by body
region and approach speed, judged against ISO/TS 15066 (``diagrams/human_contact.yaml`` on
the planar arm, ``diagrams/panda/human_contact.yaml`` beyond the report)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.contact_safety import assess
from ..core.html import Markup, esc
from ..core.html import table as html_table
from .figures import signal_into, torque_signal

REGIONS = ("hand", "chest")
SPEEDS = (0.25, 0.5)  # m/s, commanded along the 0.64 m path
PATH_LENGTH = 0.64  # m, from the TCP's start to the path's end in human_contact.yaml
STRATEGIES = ("none", "stop", "gravity", "reflex", "retract")
PANDA_REGIONS = ("hand", "forearm", "chest")
PANDA_DIAGRAM = "panda/human_contact.yaml"
PANDA_SPEEDS = (0.25, 0.5)  # m/s, trajectory.speed: the speed at the contact
START = 0.30702  # m, x of the flange's start fk(q0) in panda/human_contact.yaml
PANDA_LAG = 0.1  # s, D / K of the impedance: the flange trails its path by the speed times it
CONTACT_AT = 0.35  # s: the flange reaches the body then, at any speed (0.25 s of travel)
WINDOW = 0.55  # s run after the contact starts: longer than the 0.5 s that classify it


def planar_settings(speed: float) -> dict:
    """The planar arm's runs: the commanded speed is the path's length over its duration."""
    return {"trajectory.durations": [PATH_LENGTH / speed]}


def panda_settings(speed: float) -> dict:
    """The Panda's runs: the speed is the trajectory's; the body surface is placed where the
    flange, after CONTACT_AT - PANDA_LAG s on its path (it has reached the speed by then),
    meets it, and each run ends WINDOW after that."""
    return {"trajectory.speed": speed,
            "human.position": [round(START + speed * (CONTACT_AT - PANDA_LAG), 5), 0, 0.59],
            "solver.t_end": CONTACT_AT + WINDOW}


def past_rating(res) -> str | None:
    """The motors' excursions past their rated limits in short (``tau[5] 2.33x``), "none",
    or None for an arm that declares no rated limits (the planar arm)."""
    found = res.limits()
    if not found["checked"]:
        return None
    return ", ".join(f"{r['port'].rpartition('.')[2]}[{r['element']}] {r['ratio']:.2f}x"
                     for r in found["exceeded"]) or "none"


def clipped(d, res) -> str | None:
    """Where the command went past ``torque_limits`` (which then delivered its limit), in
    short (``tau[5] 4.60x``: the command's peak over the limit it went past), "none", or
    None for a diagram whose motors have no finite limit."""
    if "torque_limits" not in d.blocks:
        return None
    tau = res[command(d)]
    lower, upper = (np.broadcast_to(np.ravel(d.blocks["torque_limits"].p[k]), tau.shape[1:])
                    for k in ("lower", "upper"))
    if np.isinf(lower).all() and np.isinf(upper).all():
        return None
    high, low = np.max(tau, axis=0), np.min(tau, axis=0)
    with np.errstate(divide="ignore"):
        ratio = np.maximum(high / upper, low / lower)
    past = (high > upper) | (low < lower)
    return ", ".join(f"tau[{i}] {ratio[i]:.2f}x" for i in np.flatnonzero(past)) or "none"


def command(d) -> str:
    """The signal that drives ``torque_limits``: the torque the control commands."""
    return signal_into(d, "torque_limits", "in")


def _row(strategy: str, region: str, speed: float, result, res, d) -> dict:
    worst = {q: result.margin(q) for q in ("force", "pressure")}
    s = result.speed
    rated = past_rating(res)
    row = {"strategy": strategy, "region": region, "commanded_speed_m_s": speed,
           "v_contact_m_s": s and s.v_contact,
           "contacts": " + ".join(v.kind for v in result.verdicts) or "none",
           "worst": result.summary(), "force_%": worst["force"],
           "pressure_%": worst["pressure"],
           "v_max_iso_m_s": s and s.v_iso, "v_max_arm_m_s": s and s.v_arm,
           "governs": s and s.governs, "v_contact_within_v_max": s and s.within,
           "passed": result.passed}
    row = row if rated is None else {**row, "past_rated": rated}
    saturated = clipped(d, res)
    return row if saturated is None else {**row, "clipped": saturated}


def contact_table(load, path: Path, progress=None, regions=REGIONS, speeds=SPEEDS,
                  settings=planar_settings, name: str | None = None) -> dict:
    """Run ``path`` for every strategy, region and speed (``settings(speed)``: what the
    speed sets); one verdict row per run."""
    rows = []
    log = ["human.force", "human.pressure", "robot.q", "robot.qdot"]
    for strategy in STRATEGIES:
        for region in regions:
            for speed in speeds:
                d = load(path, strategy, set={"human.region": region, **settings(speed)})
                more = [command(d)] if "torque_limits" in d.blocks else []
                res = d.simulate(log=log + [torque_signal(d), *more], progress=progress)
                rows.append(_row(strategy, region, speed, assess(d, res), res, d))
    return {"diagram": name or path.name, "rows": rows}


def panda_contact_table(load, diagrams: Path, progress=None, saturated: bool = False) -> dict:
    """The Panda's table: every reaction on a clamped hand, forearm and chest at each of
    PANDA_SPEEDS; with ``saturated``, motors that deliver at most their rated torque."""
    path = diagrams / PANDA_DIAGRAM
    settings = panda_settings
    if saturated:
        limits = saturation_at_rating(load(path))

        def settings(speed):
            return {**panda_settings(speed), **limits}

    table = contact_table(load, path, progress, PANDA_REGIONS, PANDA_SPEEDS, settings,
                          PANDA_DIAGRAM)
    return {**table, "torque_limits": limits["torque_limits.upper"] if saturated else None}


def saturation_at_rating(d) -> dict:
    """The settings that make the diagram's ``torque_limits`` clip at the rated torque its
    ``robot`` declares on ``tau`` (the URDF's effort): ``{"torque_limits.lower": -effort,
    "torque_limits.upper": effort}``."""
    effort = list(d.blocks["robot"].d.inputs["tau"].limit)
    return {"torque_limits.lower": [-e for e in effort], "torque_limits.upper": effort}


COLUMNS = {"strategy": "reaction", "region": "body region",
           "commanded_speed_m_s": "commanded speed (m/s)",
           "v_contact_m_s": "speed at the contact, v_contact (m/s)", "contacts": "contacts",
           "worst": "worst margin", "force_%": "force (% of its limit)",
           "pressure_%": "pressure (% of its limit)",
           "v_max_iso_m_s": "v_max with the ISO mass M/2 + m_L (m/s)",
           "v_max_arm_m_s": "v_max with the arm's effective mass m_u (m/s)",
           "governs": "lower v_max from", "v_contact_within_v_max": "v_contact within v_max",
           "past_rated": "past the motors' rated limits (peak / rated)",
           "clipped": "commanded past the motors' reach, clipped (peak / limit)",
           "passed": "verdict"}


def _cell(key: str, value):
    """A row's value as the table shows it (the verdict flagged)."""
    if value is None:
        return "-"
    if key == "passed":
        return Markup("<span class='ok'>pass</span>" if value else
                      "<span class='flag'>fail</span>")
    if key == "past_rated" and value != "none":
        return Markup(f"<span class='flag'>{esc(value)}</span>")
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.0f}" if key.endswith("%") else f"{value:.3f}"
    return value


def _table(table: dict) -> list[str]:
    rows = table["rows"]
    return [html_table([COLUMNS[k] for k in rows[0]],
                       [[_cell(k, v) for k, v in row.items()] for row in rows])]


def panda_contact_section(table: dict) -> list[str]:
    """The Panda's section beyond the report: what differs from the planar one, the rows."""
    return ["<h2>Is the contact safe on the Panda? (ISO/TS 15066, in 3-D)</h2>",
            f"<p><code>diagrams/{esc(table['diagram'])}</code>: the flange moves "
            "along +x at the set speed (<code>trajectory.speed</code>, reached before the "
            "contact) into a clamped hand, forearm or chest, a plane x = const placed where "
            f"the flange meets it {CONTACT_AT:g} s after the start; the "
            "momentum observer and monitor of the Panda's collision reactions start each "
            "reaction. The verdict and v_max are those of the planar table above, by the same "
            "functions: m_R = M/2 with the Panda's moving mass M = 16.06 kg (no payload), "
            "m_u from the flange's own Jacobian along the normal. Each run ends "
            f"{WINDOW:g} s after the contact starts; signals every 1 ms (rk4).</p>",
            *_rating_note(table), *_table(table)]


def _rating_note(table: dict) -> list[str]:
    """What a verdict means where the commanded torque went past the motors' rating."""
    past = [r for r in table["rows"] if r.get("past_rated") not in (None, "none")]
    if not past:
        return []
    return [f"<p class='doubt'><b>{len(past)} of {len(table['rows'])} runs go past the "
            "motors' rated torque or joint speed</b> (the URDF's effort and velocity limits; "
            "column \"past the motors' rated limits\"): the plant delivers whatever the "
            "control commands, so those verdicts hold only for motors that could; a real "
            "arm would saturate or stop on its own limits, and its contact would differ.</p>"]


def changed_verdicts(ideal: dict, saturated: dict) -> list[str]:
    """The runs whose verdict differs between the two tables (``retract forearm 0.5 m/s:
    pass -> fail``)."""
    def key(row):
        return row["strategy"], row["region"], row["commanded_speed_m_s"]

    def word(passed):
        return "pass" if passed else "fail"

    before = {key(r): r["passed"] for r in ideal["rows"]}
    return [f"{r['strategy']} {r['region']} {r['commanded_speed_m_s']:g} m/s: "
            f"{word(before[key(r)])} -> {word(r['passed'])}"
            for r in saturated["rows"] if key(r) in before and before[key(r)] != r["passed"]]


def panda_saturated_section(table: dict, ideal: dict | None) -> list[str]:
    """The Panda's runs again with motors that deliver at most their rated torque: what
    changes against the table of ``ideal`` motors, and the rows."""
    rows = table["rows"]
    clip = [r for r in rows if r.get("clipped") not in (None, "none")]
    changed = changed_verdicts(ideal, table) if ideal else []
    if not ideal:
        said = ""
    elif changed:
        said = (f"{len(changed)} of the verdicts change{'s' if len(changed) == 1 else ''}: "
                + "; ".join(changed) + ".")
    else:
        said = "No verdict changes."
    return ["<h2>The same contacts with motors that saturate at their rating</h2>",
            f"<p>The runs above with <code>torque_limits</code> clipping the commanded "
            "torque at the URDF's effort, &plusmn;["
            f"{esc(', '.join(f'{e:g}' for e in table['torque_limits']))}] N*m by joint, and the "
            "momentum observer fed the torque the motors deliver. A run whose command stays "
            "within the rating is the run above; the clip acts in "
            f"{len(clip)} of {len(rows)} runs (column \"commanded past the motors' "
            f"reach\"). <b>{esc(said)}</b></p>",
            "<p class='doubt'>Joint speeds are not limited: a real Panda stops when a joint "
            "goes past its velocity limit, and this model does not. Where joint 6 saturates "
            "under the impedance's push the arm leaves its path, and the joint speeds go "
            "many times past their ratings (column \"past the motors' rated limits\"): "
            "those verdicts hold for an arm that would keep moving, which the real one "
            "would not.</p>", *_table(table)]


def contact_section(table: dict) -> list[str]:
    """The page section: what is checked, then one row per run."""
    parts = ["<h2>Is the contact safe for the person? (ISO/TS 15066)</h2>",
             f"<p><code>diagrams/{esc(table['diagram'])}</code>: the TCP moves at a "
             "constant commanded speed through a clamped body region (hand or chest); each "
             "reaction starts when the collision monitor trips. A contact that ends within "
             "0.5 s is transient (its peaks against the transient limits), a longer one is "
             "quasi-static (peaks after 0.5 s against the quasi-static limits); the margins "
             "are the worst over the contacts, in % of the limit (force per region, pressure "
             "on the region's most sensitive area at 1 cm^2: the quantities ISO/TS 15066 "
             "limits; its energy transfer F_max^2 / (2 k) enters through v_max). v_max "
             "is the Annex A speed limit F_max / sqrt(mu k) with the standard's robot mass "
             "M/2 + m_L and with the arm's effective mass m_u along the motion at the "
             "contact (a clamped region cannot recoil: mu = m_R); the lower one governs the "
             "speed check against v_contact, the contact point's speed when the contact "
             "starts. The simulated impact follows m_u. Signals are sampled every 1 ms (a "
             "clamped hand's impact lasts about 20 ms; its peak is then within 0.3 %). "
             "Limits: the shipped ISO/TS 15066 table "
             "(<code>blocks/robot/body_regions.yaml</code>, with its sources).</p>"]
    return parts + _table(table)
