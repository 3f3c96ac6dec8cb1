"""Claims of the report checked against a figure of merit of the run: the comparison, values
the run does not define, claims on another figure's value, by how much a claim misses, how
each value is rounded and named on the page, and the figures of merit behind the claims
(overshoot of the move, passes of the target) on closed-form responses."""

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hrisim.analysis import metrics

from hrisim.report.claims import Claim, check, faster_and_noisier, without_ringing
from hrisim.report.format import DECIMALS, LABELS, decimals, format_merit, format_value

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
ROBOTS = DIAGRAMS.parent / "blocks" / "robot" / "robots"


def test_a_claim_holds_or_misses_by_the_distance_to_its_threshold():
    small = Claim("max_overshoot_of_move_%", "<=", 5.0)
    ok = check(small, {"max_overshoot_of_move_%": 4.99})
    assert ok.holds and ok.miss == 0.0 and ok.text().endswith("agrees")
    bad = check(small, {"max_overshoot_of_move_%": 34.84})
    assert not bad.holds and bad.miss == pytest.approx(29.84) and bad.state == "differs"
    assert bad.text() == ("largest overshoot of any axis, of the size of the move = 34.8 % "
                          "(needs ≤ 5 %): DIFFERS, misses by 29.8 %")
    above = check(Claim("min_m_kin_after_leaving_alpha", ">=", 0.08),
                  {"min_m_kin_after_leaving_alpha": 0.0585})
    assert not above.holds and above.miss == pytest.approx(0.0215)
    assert not check(Claim("false_alarms", "<", 0), {"false_alarms": 0}).holds
    assert check(Claim("false_alarms", "<=", 0), {"false_alarms": 0}).holds


def test_a_time_not_reached_by_the_end_of_the_run_is_longer_than_the_run():
    fast = check(Claim("settling_2%_s", "<=", 5.0), {"settling_2%_s": None})
    assert not fast.holds and math.isinf(fast.miss) and fast.state == "differs"
    assert fast.text() == ("settling time (2 % band) = not settled (needs ≤ 5 s): DIFFERS, "
                           "not settled by the end of the run")
    assert check(Claim("settling_2%_s", ">=", 5.0), {"settling_2%_s": None}).holds


@pytest.mark.parametrize("op", ["<=", ">=", "<", ">"])
def test_a_claim_on_a_value_the_run_does_not_define_is_neither_true_nor_false(op):
    # a residual whose noise had the detector tripped before the contact: no delay, and a
    # delay of 0 s is no detection at all, whichever way the claim compares
    tripped = {"detection_delay_s": 0.0, "tripped_before_contact": True, "false_alarms": 240}
    verdict = check(Claim("detection_delay_s", op, 0.1), tripped)
    assert not verdict.holds and verdict.state == "cannot check"
    assert "CANNOT BE CHECKED" in verdict.text() and "0.000 s" not in verdict.text()
    assert check(Claim("detection_delay_s", op, 0.1),
                 {**tripped, "detection_delay_s": None}).state == "cannot check"
    missing = check(Claim("noise_of_threshold_%", op, 10.0), {})
    assert missing.state == "cannot check" and not missing.holds


def test_a_claim_against_another_figure_takes_that_figures_value():
    claims = faster_and_noisier("18", higher=True)
    others = {"18": {"residual_rise_time_s": 0.222, "noise_of_threshold_%": 16.0}}
    fast = {"residual_rise_time_s": 0.021, "noise_of_threshold_%": 164.0}
    verdicts = [check(c, fast, others) for c in claims]
    assert all(v.holds for v in verdicts)
    assert verdicts[0].text() == ("rise time (10-90 %) of the residual to the contact torque, "
                                  "same run without noise = 0.021 s (needs < figure 18's "
                                  "0.222 s): agrees")
    slow = {"residual_rise_time_s": 1.7, "noise_of_threshold_%": 1.6}
    assert all(check(c, slow, others).holds for c in faster_and_noisier("18", higher=False))
    assert not any(check(c, slow, others).holds for c in claims)
    undefined = check(claims[0], fast, {"18": {}})
    assert undefined.state == "cannot check" and "figure 18 does not define it" in \
        undefined.text()
    with pytest.raises(ValueError, match="figure 18, which was not run"):
        check(claims[0], fast, {})


def test_claims_name_known_figures_of_merit_and_comparisons():
    with pytest.raises(ValueError, match="no figure of merit 'overshoot'"):
        Claim("overshoot", "<=", 1.0)
    with pytest.raises(ValueError, match="one of <=, >=, <, >"):
        Claim("false_alarms", "==", 1)
    with pytest.raises(ValueError, match="not both"):
        Claim("false_alarms", "<=")


def test_values_are_rounded_by_their_unit_and_never_to_a_zero_they_are_not():
    assert format_value("detection_delay_s", 0.04499999999999993) == "0.045 s"
    assert format_value("final_q_joints_deg", [-1e-12 + 0.0, 2.0149, None]) == \
        "q1 -1.0e-12, q2 2.015, q3 n/a deg"
    assert format_value("overshoot_axes_mm", [76.43, 1.05]) == "x 76.4, y 1.1 mm"
    assert format_value("detection_delay_s", None) == "never detected"
    assert format_value("max_deviation_deg", 8.37e-13) == "8.4e-13 deg"
    assert format_value("tripped_before_contact", True) == "yes"
    assert format_merit("false_alarms", 3) == "false alarms before contact: 3"
    # a threshold is shown as written: never "needs ≤ 0.000 deg" for 1e-6 deg
    text = check(Claim("max_deviation_deg", "<=", 1e-6), {"max_deviation_deg": 8.37e-13}).text()
    assert text == "largest deviation from q_i = 8.4e-13 deg (needs ≤ 1e-06 deg): agrees"
    # one unit, one rounding: the same quantity never shows at two precisions in a section
    for unit, places in DECIMALS.items():
        keys = [k for k, (_, u) in LABELS.items() if u == unit]
        assert {decimals(k) for k in keys} <= {places, 2}, unit
    assert decimals("min_m_kin") == decimals("initial_m_kin") == decimals("final_m_kin")


def _free_response(zeta, omega, t):
    """e(t)/e(0) of e'' + 2 zeta omega e' + omega^2 e = 0 from rest."""
    wd = omega * np.sqrt(1 - zeta**2)
    return np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2)
                                         * np.sin(wd * t))


def test_overshoot_is_a_share_of_the_whole_move_on_a_closed_form_step():
    zeta, t = 0.5, np.linspace(0, 20, 20001)
    peak = np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2))  # 16.3 % of each axis's own start
    e0 = np.array([0.04, -1.45])  # a small move of x in a large move of y
    target = np.array([0.5, 0.5])
    y = target + np.outer(_free_response(zeta, 1.0, t), e0)
    units, own = metrics.overshoot_per_axis(y, target)
    assert own == pytest.approx([100 * peak] * 2, rel=1e-6)
    move = np.linalg.norm(e0)
    assert metrics.overshoot_of_move(y, target) == \
        pytest.approx(100 * peak * np.abs(e0) / move, rel=1e-6)
    assert units == pytest.approx(peak * np.abs(e0), rel=1e-6)
    assert metrics.overshoot_of_move(np.ones((5, 2)), [1, 1]) == [None, None]


def test_passes_of_the_target_count_ringing_not_noise():
    t = np.linspace(0, 60, 60001)
    ringing = np.outer(_free_response(0.1, 1.0, t), [1.0])
    # the n-th extremum is peak^n of the move; it counts while it exceeds the 2 % band
    peak = np.exp(-np.pi * 0.1 / np.sqrt(1 - 0.01))
    expected = int(np.floor(np.log(0.02) / np.log(peak)))
    assert metrics.target_crossings(ringing, 0.0) == [expected]
    critical = np.outer((1 + t) * np.exp(-t), [1.0])  # zeta = 1: approaches, never passes
    assert metrics.target_crossings(critical, 0.0) == [0]
    noisy = critical + 0.01 * np.sin(37 * t)[:, None]  # wobbles on the target within 2 %
    assert metrics.target_crossings(noisy, 0.0) == [0]


def test_critically_damped_and_without_ringing_are_one_check_in_the_report_and_beyond():
    from hrisim.report.beyond import scenarios
    from hrisim.report.scenarios import FIGURES

    runs = {f.number: f for f in FIGURES + scenarios()}
    for number in ("9", "P2"):
        assert set(without_ringing()) <= set(runs[number].claims)
    for fig in runs.values():
        if "critically damped" in fig.report_says or "without ringing" in fig.report_says:
            assert set(without_ringing()) <= set(fig.claims), fig.number
            assert not any("overshoot" in c.metric for c in fig.claims), fig.number


def test_the_picture_of_a_variant_is_that_variant_with_its_disabled_blocks_grey(tmp_path):
    from hrisim.core.diagram import load
    from hrisim.report.scenarios import diagram_picture

    def picture(diagram, variant):
        fig = SimpleNamespace(diagram=diagram, variant=variant)
        d = load(DIAGRAMS / f"{diagram}.yaml", variant)
        return (tmp_path / diagram_picture(fig, d, tmp_path)).read_text()

    grey = "#dddddd"
    tuned, no_gravity = picture("joint_pd", "tuned"), picture("joint_pd", "no_gravity")
    assert grey not in tuned and grey in no_gravity
    assert grey in picture("collision", "clean")  # its noise source is off
    assert grey not in picture("collision", "noise_KI100")
    assert sorted(p.name for p in (tmp_path / "diagrams").iterdir()) == [
        "collision.clean.svg", "collision.noise_KI100.svg", "joint_pd.no_gravity.svg",
        "joint_pd.tuned.svg"]


def test_the_contact_table_has_headers_people_read():
    from hrisim.analysis.contact_safety import Assessment

    from hrisim.report.contact import COLUMNS, _row, contact_section

    unrated = SimpleNamespace(limits=lambda: {"checked": [], "exceeded": []})
    planar = SimpleNamespace(blocks={"robot": None})  # no torque_limits block
    row = _row("stop", "hand", 0.25, Assessment("hand", [], None), unrated, planar)
    # the planar arm has no rated limits and its motors no clip
    assert set(row) == set(COLUMNS) - {"past_rated", "clipped"}
    html = "".join(contact_section({"diagram": "human_contact.yaml", "rows": [row]}))
    assert "commanded speed (m/s)" in html and "commanded_speed_m_s" not in html


def test_the_contact_table_says_each_value_as_the_page_reads_it():
    """Each row as a reader sees it (parsed back from the page): speeds to 1 mm/s, margins
    to 1 %, a missing value as '-', yes/no, the verdict flagged when it fails."""
    from lxml import html as lxml_html

    from hrisim.report.contact import COLUMNS, contact_section

    row = {"strategy": "stop", "region": "hand", "commanded_speed_m_s": 0.25,
           "v_contact_m_s": 0.2512, "contacts": "transient <1 ms", "worst": "force 80 %",
           "force_%": 80.4, "pressure_%": None, "v_max_iso_m_s": 0.3, "v_max_arm_m_s": 0.41,
           "governs": "ISO", "v_contact_within_v_max": True, "passed": True}
    failed = {**row, "strategy": "none", "force_%": 120.0, "v_contact_within_v_max": False,
              "passed": False}
    page = "".join(contact_section({"diagram": "human_contact.yaml", "rows": [row, failed]}))
    rows = [[cell.text_content() for cell in tr.xpath("th|td")]
            for tr in lxml_html.fromstring(page).xpath("//table//tr")]
    assert rows[0] == [COLUMNS[k] for k in row]
    assert rows[1:] == [
        ["stop", "hand", "0.250", "0.251", "transient <1 ms", "force 80 %", "80", "-", "0.300",
         "0.410", "ISO", "yes", "pass"],
        ["none", "hand", "0.250", "0.251", "transient <1 ms", "force 80 %", "120", "-",
         "0.300", "0.410", "ISO", "no", "fail"]]
    assert page.count("<span class='flag'>fail</span>") == 1


def test_the_panda_contact_table_names_the_motors_past_their_rated_torque():
    """The Panda table's rated-limit column against the URDF's own effort and the logged
    torque, and the page's warning exactly when a run commands more than the rating."""
    import xml.etree.ElementTree as ET

    from hrisim import load
    from hrisim.report.contact import (
        PANDA_DIAGRAM,
        panda_contact_section,
        panda_settings,
        past_rating,
    )
    from hrisim.report.figures import torque_signal

    d = load(DIAGRAMS / PANDA_DIAGRAM, "retract",
             set={"human.region": "hand", **panda_settings(0.25)})
    tau = torque_signal(d)
    res = d.simulate(log=["robot.q", "robot.qdot", tau])
    urdf = ET.parse(ROBOTS / "panda.urdf").getroot()
    rated = [j.find("limit") for j in urdf.iter("joint") if j.get("type") == "revolute"]
    assert len(rated) == 7
    parts = set()
    for port, signal, key in (("tau", tau, "effort"), ("qdot", "robot.qdot", "velocity")):
        ratio = np.max(np.abs(res[signal]), axis=0) / [float(r.get(key)) for r in rated]
        parts |= {f"{port}[{i}] {r:.2f}x" for i, r in enumerate(ratio) if r > 1}
    assert "tau[5] 1.52x" in parts  # retract drives joint 6 past its 12 N*m
    text = past_rating(res)
    assert set(text.split(", ")) == parts
    rows = [{"strategy": "stop", "past_rated": text, "passed": True},
            {"strategy": "none", "past_rated": "none", "passed": False}]
    page = "".join(panda_contact_section({"diagram": PANDA_DIAGRAM, "rows": rows}))
    assert "1 of 2 runs go past the motors' rated torque or joint speed" in page
    calm = "".join(panda_contact_section({"diagram": PANDA_DIAGRAM, "rows": rows[1:]}))
    assert "rated torque or joint speed" not in calm


def _urdf_effort() -> np.ndarray:
    import xml.etree.ElementTree as ET

    urdf = ET.parse(ROBOTS / "panda.urdf").getroot()
    return np.array([float(j.find("limit").get("effort")) for j in urdf.iter("joint")
                     if j.get("type") == "revolute"])


def test_saturating_panda_motors_deliver_at_most_their_rated_torque_to_arm_and_observer():
    """Retract on the hand at 0.25 m/s commands joint 6 past its 12 N*m: with the motors
    clipped at the URDF effort, what reaches the arm and the observer is the command
    clipped there, the clip column says by how much, and a run whose command stays within
    the rating (stop) is the ideal motors' run bit for bit."""
    from hrisim import load
    from hrisim.report.contact import (
        PANDA_DIAGRAM,
        clipped,
        panda_settings,
        saturation_at_rating,
    )

    path = DIAGRAMS / PANDA_DIAGRAM
    effort = _urdf_effort()
    limits = saturation_at_rating(load(path))
    assert limits == {"torque_limits.lower": list(-effort), "torque_limits.upper": list(effort)}
    log = ["reaction.tau", "torque_limits.out", "human.force"]
    d = load(path, "retract", set={"human.region": "hand", **panda_settings(0.25), **limits})
    assert d.graph.drivers[("robot", "tau")][0][:2] == ("torque_limits", "out")
    assert d.graph.drivers[("observer", "tau")][0][:2] == ("torque_limits", "out")
    res = d.simulate(log=log)
    command, delivered = res["reaction.tau"], res["torque_limits.out"]
    np.testing.assert_array_equal(delivered, np.clip(command, -effort, effort))
    ratio = np.max(np.abs(command), axis=0) / effort
    assert ratio[5] > 1 and np.max(np.abs(delivered[:, 5])) == effort[5]
    assert clipped(d, res) == ", ".join(f"tau[{i}] {r:.2f}x" for i, r in enumerate(ratio)
                                        if r > 1)
    runs = [load(path, "stop", set={"human.region": "hand", **panda_settings(0.25), **extra})
            .simulate(log=log) for extra in ({}, limits)]
    assert np.max(np.abs(runs[0]["reaction.tau"]) / effort) < 1  # within the rating
    np.testing.assert_array_equal(runs[0]["human.force"], runs[1]["human.force"])
    assert clipped(load(path), runs[0]) is None  # ideal motors: no clip column


def test_the_saturated_panda_section_names_the_verdicts_that_change():
    from hrisim.report.contact import changed_verdicts, panda_saturated_section

    def rows(*passed):
        return [{"strategy": s, "region": "hand", "commanded_speed_m_s": 0.5, "passed": p,
                 "clipped": c} for (s, c), p in zip((("stop", "none"), ("retract", "tau[5] 2.92x")),
                                                    passed, strict=True)]

    ideal = {"rows": rows(True, True)}
    saturated = {"rows": rows(True, False), "torque_limits": [87, 12]}
    assert changed_verdicts(ideal, saturated) == ["retract hand 0.5 m/s: pass -> fail"]
    page = "".join(panda_saturated_section(saturated, ideal))
    assert "the clip acts in 1 of 2 runs" in page and "[87, 12] N*m" in page
    assert "1 of the verdicts changes: retract hand 0.5 m/s: pass -&gt; fail." in page
    same = "".join(panda_saturated_section({**saturated, "rows": ideal["rows"]}, ideal))
    assert "No verdict changes." in same


def test_the_clip_column_reads_each_side_against_its_own_limit():
    """lower -.inf, upper [2, .inf]: a command of -5 on joint 0 is not clipped, 3 is 1.5x
    its upper limit; open limits on both sides give no column."""
    from hrisim.report.contact import clipped

    def diagram(lower, upper):
        return SimpleNamespace(
            blocks={"torque_limits": SimpleNamespace(p={"lower": lower, "upper": upper})},
            graph=SimpleNamespace(drivers={("torque_limits", "in"): [("reaction", "tau", 0)]}))

    res = {"reaction.tau": np.array([[-5.0, 1.0], [3.0, 100.0]])}
    assert clipped(diagram(-np.inf, np.array([2.0, np.inf])), res) == "tau[0] 1.50x"
    assert clipped(diagram(np.array([-4.0, -1.0]), 10.0), res) == "tau[0] 1.25x, tau[1] 10.00x"
    assert clipped(diagram(-np.inf, np.inf), res) is None
