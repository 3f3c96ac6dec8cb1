"""Contact verdicts (ISO/TS 15066 power and force limiting) on constructed force profiles, the
Annex A speed limit against a hand-computed example, and a run of the human-contact diagram."""

import json
from pathlib import Path

import numpy as np
import pytest
from hrisim.analysis import metrics
from hrisim.analysis.contact_safety import assess, region_limits
from hrisim.blocks.robot.body_regions import load_body_regions
from hrisim.blocks.robot.model import arm_model
from hrisim.blocks.robot.params import load_robot

from hrisim.core.diagram import load

ROOT = Path(__file__).resolve().parents[1]
CHEST = metrics.ContactLimits(140, 280, 120, 240, 25e3)
T = np.arange(0, 2.0, 1e-3)


def pulse(t, start, width, peak):
    """A half-sine force pulse of ``width`` s from ``start``."""
    phase = (t - start) / width
    return np.where((phase > 0) & (phase < 1), peak * np.sin(np.pi * phase), 0.0)


def test_a_short_contact_is_transient_and_reported_against_the_transient_limit():
    force = pulse(T, 0.5, 0.02, 173.6)
    (verdict,) = metrics.contact_verdicts(T, force, CHEST)
    assert verdict.kind == "transient" and verdict.passed
    assert verdict.start == pytest.approx(0.501) and verdict.end == pytest.approx(0.520)
    assert verdict.worst.ratio == pytest.approx(173.6 / 280, rel=1e-6)
    assert str(verdict.worst) == "62 % of the transient force limit"


def test_a_held_contact_is_quasi_static_and_each_phase_has_its_own_limit():
    # an impact of 200 N on top of 150 N held: 350 N (transient: 125 %), then 150 N held
    # (quasi-static: 107 %)
    force = pulse(T, 0.2, 0.02, 200) + np.where(T >= 0.21, 150.0, 0.0)
    (verdict,) = metrics.contact_verdicts(T, force, CHEST, pressure=force / 2)
    assert verdict.kind == "quasi-static" and verdict.end is None and not verdict.passed
    ratios = {(c.quantity, c.phase): c.ratio for c in verdict.checks}
    assert ratios[("force", "transient")] == pytest.approx((200 * np.sin(np.pi / 2) + 150) / 280,
                                                           rel=2e-3)
    assert ratios[("force", "quasi-static")] == pytest.approx(150 / 140)
    assert ratios[("pressure", "quasi-static")] == pytest.approx(75 / 120)
    assert set(ratios) == {(q, p) for q in ("force", "pressure")
                           for p in ("transient", "quasi-static")}
    assert str(verdict.worst) == "125 % of the transient force limit"  # 350 / 280


def test_the_worst_margin_is_in_the_quantity_the_standard_limits():
    # a 290 N transient on the hand (280 N): 103.6 % of the force limit. The energy k d^2 / 2
    # of the undamped spring is F^2 / (2 k), 107.3 % of F_max^2 / (2 k): the same criterion,
    # squared, which is not a limit of its own
    hand = metrics.ContactLimits(140, 280, 200, 400, 75e3)
    (verdict,) = metrics.contact_verdicts(T, pulse(T, 0.5, 0.02, 290.0), hand)
    assert verdict.worst.quantity == "force" and not verdict.passed
    assert verdict.worst.ratio == pytest.approx(290 / 280, rel=1e-4)
    assert str(verdict.worst) == "104 % of the transient force limit"
    with pytest.raises(ValueError, match="limits force and pressure"):
        hand.limit("energy", "transient")


def test_separate_contacts_are_judged_one_by_one_and_a_forbidden_one_fails():
    force = pulse(T, 0.1, 0.01, 50) + pulse(T, 1.0, 0.01, 300)
    first, second = metrics.contact_verdicts(T, force, CHEST, pressure=force / 2)
    assert first.passed and not second.passed
    assert second.worst.quantity == "force" and second.worst.ratio == pytest.approx(300 / 280,
                                                                                    rel=1e-3)
    face = metrics.ContactLimits(65, None, 110, None, 75e3)
    (hit,) = metrics.contact_verdicts(T, pulse(T, 0.1, 0.01, 1.0), face)
    assert not hit.passed and str(hit.worst) == "transient force: contact not permissible"
    assert metrics.contact_verdicts(T, np.zeros_like(T), CHEST) == []
    # still pressing 0.3 s into a contact when the run ends: not classified
    (late,) = metrics.contact_verdicts(T, np.where(T >= 1.7, 100.0, 0.0), CHEST)
    assert late.kind == "unclassified" and late.end is None
    assert {c.phase for c in late.checks} == {"transient"}


def test_annex_a_speed_limit_against_a_hand_computed_example():
    # Hand (k 75 N/mm, m_H 0.6 kg) hit by the planar3 arm (M 12.7 kg, no payload):
    # m_R = 6.35 kg, mu = 1/(1/0.6 + 1/6.35) = 0.548201 kg,
    # mu k = 41115.11 N kg/m, v_max = 280 N / sqrt(mu k) = 280 / 202.7686 = 1.380884 m/s
    m_r = metrics.iso_robot_mass(12.7, 0.0)
    assert m_r == 6.35
    assert metrics.reduced_mass(0.6, m_r) == pytest.approx(0.548201, rel=1e-6)
    v_max = metrics.annex_a_speed_limit(280, 75e3, 0.6, m_r)
    assert v_max == pytest.approx(1.380884, rel=1e-6)
    # the energy at that speed is the permissible F^2 / (2 k)
    assert 0.5 * metrics.reduced_mass(0.6, m_r) * v_max**2 == pytest.approx(280**2 / 150e3)
    # pressure-limited: p_max A = 190 N/cm^2 * 1 cm^2 = 190 N gives 190 / 202.7686 m/s
    assert metrics.annex_a_speed_limit(190, 75e3, 0.6, m_r) == pytest.approx(0.937029, rel=1e-5)


def test_effective_mass_along_a_direction_matches_the_cartesian_inertia():
    arm = arm_model(load_robot("planar3"))
    q = np.radians([-60.0, -30.0, 20.0])
    J, M = arm.eval("J", q), arm.eval("M", q)
    Lambda = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    for u in ([1, 0], [0, 1], [1, 1]):
        u = np.asarray(u, float) / np.linalg.norm(u)
        assert metrics.effective_mass(J, M, u) == pytest.approx(1 / (u @ np.linalg.inv(Lambda)
                                                                     @ u))
    # stretched out (q2 = q3 = 0): Lambda is singular, m_u stays finite across the arm and
    # infinite along it (the links cannot move the tip along themselves)
    q = np.zeros(3)
    J, M = arm.eval("J", q), arm.eval("M", q)
    assert np.isfinite(metrics.effective_mass(J, M, [0, 1]))
    assert metrics.effective_mass(J, M, [1, 0]) == float("inf")


def test_region_limits_take_the_most_sensitive_area_unless_one_is_named():
    table = load_body_regions()
    chest = region_limits(table, "chest")
    assert (chest.pressure_quasi_static, chest.pressure_transient) == (120, 240)
    assert region_limits(table, "chest", area="pectoral_muscle").pressure_quasi_static == 170
    with pytest.raises(KeyError, match="sternum, pectoral_muscle"):
        region_limits(table, "chest", area="elbow")


def test_the_human_contact_diagram_gives_a_verdict_and_the_speed_limits():
    d = load(ROOT / "diagrams/human_contact.yaml", variant="stop",
             set={"trajectory.durations": [1.28], "solver.t_end": 1.0})
    res = d.simulate()
    result = assess(d, res)
    assert result.passed and result.verdicts[0].kind == "transient"
    speed = result.speed
    assert speed.m_iso == 6.35 and 0 < speed.v_contact < 0.5
    # clamped: mu = m_R, v_max = 280 / sqrt(m_R k)
    assert speed.v_iso == pytest.approx(280 / np.sqrt(6.35 * 75e3))
    assert speed.v_arm == pytest.approx(280 / np.sqrt(speed.m_arm * 75e3))
    assert result.summary().startswith("hand: ")


def test_the_highest_safe_speed_is_the_fastest_with_every_slower_point_passing():
    import pandas as pd
    from hrisim.analysis.safe_speed import best_per_setting, safe_speeds

    axes = ["trajectory.durations", "reaction.strategy", "human.region"]
    rows = []
    for strategy, passes in (("stop", [1, 1, 0, 1]), ("none", [0, 1, 1, 1])):
        for duration, v, ok in zip([2.0, 1.0, 0.5, 0.25], [0.1, 0.2, 0.4, 0.8], passes):
            rows.append({axes[0]: duration, axes[1]: strategy, axes[2]: "hand",
                         "contact_pass": ok, "v_contact": v, "contact_worst_%": 150.0})
    table = safe_speeds(pd.DataFrame(rows), axes).set_index("reaction.strategy")
    # stop: safe up to 0.2 m/s (0.4 fails, 0.8 passing again does not count)
    assert table.loc["stop", "highest_safe_v_contact"] == 0.2
    assert table.loc["stop", "first_unsafe_v_contact"] == 0.4
    assert table.loc["stop", "trajectory.durations"] == 1.0
    assert np.isnan(table.loc["none", "highest_safe_v_contact"])
    best = best_per_setting(table.reset_index(), axes)
    assert list(best["reaction.strategy"]) == ["none", "stop"]
    assert list(best["settings_at_best"]) == [1, 1] and list(best["settings"]) == [1, 1]


def test_a_study_with_two_contact_instances_answers_the_safe_speed_per_instance():
    # contact:limits=my_lab and contact:limits=iso_ts_15066 on the same runs: the stricter
    # set fails from 0.4 m/s, the other only at 0.8 m/s; each is answered on its own row
    import pandas as pd
    from hrisim.analysis.safe_speed import INSTANCE, best_per_setting, safe_speeds

    axes = ["trajectory.durations", "reaction.strategy"]
    mine, iso = "{limits=my_lab}", "{limits=iso_ts_15066}"
    rows = []
    for duration, v in zip([2.0, 1.0, 0.5, 0.25], [0.1, 0.2, 0.4, 0.8]):
        rows.append({axes[0]: duration, axes[1]: "stop",
                     f"contact_pass{mine}": float(v < 0.3), f"v_contact{mine}": v,
                     f"contact_worst_%{mine}": 100 * v / 0.3,
                     f"contact_pass{iso}": float(v < 0.6), f"v_contact{iso}": v,
                     f"contact_worst_%{iso}": 100 * v / 0.6})
    table = safe_speeds(pd.DataFrame(rows), axes).set_index(INSTANCE)
    assert list(table.index) == ["contact:limits=my_lab", "contact:limits=iso_ts_15066"]
    assert table.loc["contact:limits=my_lab", "highest_safe_v_contact"] == 0.2
    assert table.loc["contact:limits=my_lab", "first_unsafe_worst_%"] == pytest.approx(
        100 * 0.4 / 0.3)
    assert table.loc["contact:limits=iso_ts_15066", "highest_safe_v_contact"] == 0.4
    assert table.loc["contact:limits=iso_ts_15066", "first_unsafe_v_contact"] == 0.8
    best = best_per_setting(table.reset_index(), axes)
    assert sorted(zip(best[INSTANCE], best["highest_safe_v_contact"])) == [
        ("contact:limits=iso_ts_15066", 0.4), ("contact:limits=my_lab", 0.2)]


def test_a_sweep_with_the_contact_metric_gives_a_verdict_per_point(tmp_path):
    import hrisim

    df = hrisim.sweep(ROOT / "diagrams/human_contact.yaml", grid={
        "trajectory.durations": [1.28, 0.64], "reaction.strategy": ["stop"]},
        metrics=["contact"], t_end=1.2, out=tmp_path / "study")
    assert list(df["status"]) == ["ok", "ok"]
    assert df["v_contact"].is_monotonic_increasing and df["contact_force_%"].gt(0).all()
    assert set(df["contact_pass"]) <= {0.0, 1.0}
    info = json.loads((tmp_path / "study" / "study.json").read_text())
    assert info["safe_speeds"][0]["reaction.strategy"] == "stop"
    assert "Highest safe approach speed" in (tmp_path / "study" / "index.html").read_text()


def test_the_contact_metric_on_a_diagram_without_a_human_contact_says_so(tmp_path):
    import hrisim
    from hrisim.core.errors import DiagramError

    with pytest.raises(DiagramError, match="no HumanContact block 'human'") as caught:
        hrisim.sweep(ROOT / "diagrams/collision_reaction.yaml",
                     grid={"reaction.strategy": ["stop"]}, metrics=["contact"], t_end=0.01,
                     out=tmp_path / "study")
    (problem,) = caught.value.problems
    assert problem.where == "--metric contact" and "block=NAME" in problem.fix
    assert not (tmp_path / "study").exists()  # refused before anything ran or was written


FORCE_ONLY = """\
sources:
  lab: {cite: "a lab's own force measurements", licence: "internal"}
limit_sets:
  lab_force: {source: lab, about: "force per region only"}
regions:
  hand:
    name: Hands and fingers
    spring_constant: 75 N/mm
    effective_mass: 0.6 kg
    source: lab
    limits:
      lab_force:
        force: {quasi_static: 140 N, transient: 280 N}
"""


def test_a_limit_set_without_pressure_limits_judges_force_only_and_says_so(tmp_path):
    import pandas as pd

    import hrisim

    table_file = tmp_path / "force_only.yaml"
    table_file.write_text(FORCE_ONLY)
    limits = region_limits(load_body_regions(table_file), "hand", "lab_force")
    assert limits.not_judged == ("pressure",)
    assert limits.notes() == ("pressure not judged (no limit in set lab_force)",)
    # 140 N over 1 cm^2: judged on force only (50 % of 280 N), never "not permissible"
    force = pulse(T, 0.5, 0.02, 140.0)
    (verdict,) = metrics.contact_verdicts(T, force, limits, pressure=force)
    assert verdict.passed and {c.quantity for c in verdict.checks} == {"force"}
    assert verdict.worst.ratio == pytest.approx(0.5, rel=1e-6)

    diagram = ROOT / "diagrams/human_contact.yaml"
    mine = {"human.regions": str(table_file), "trajectory.durations": [1.28]}
    d = load(diagram, variant="stop", set={**mine, "solver.t_end": 1.0})
    result = assess(d, d.simulate(), limit_set="lab_force")
    assert result.passed and result.margin("pressure") is None
    assert result.summary().endswith("; pressure not judged (no limit in set lab_force)")

    df = hrisim.sweep(diagram, grid={"reaction.strategy": ["stop"]}, set=mine,
                      metrics=["contact:limits=lab_force"], t_end=1.0, out=tmp_path / "s")
    row = pd.read_parquet(tmp_path / "s" / "results.parquet").iloc[0]
    peak = d.simulate(log=["human.force"])["human.force"].max()
    assert row["status"] == "ok" and row["contact_pass"] == 1
    assert row["contact_force_%"] == pytest.approx(100 * peak / 280, rel=1e-9)
    assert row["contact_worst_%"] == row["contact_force_%"]
    assert np.isnan(row["contact_pressure_%"])
    assert row["contact_note"] == "pressure not judged (no limit in set lab_force)"
    assert df["contact_note"].tolist() == [row["contact_note"]]
    assert "pressure not judged (no limit in set lab_force)" in \
        (tmp_path / "s" / "index.html").read_text()


def test_every_region_of_the_shipped_set_has_force_and_pressure_limits():
    # ISO/TS 15066 Table A.2 limits both for every body region: nothing is left unjudged
    table = load_body_regions()
    for key in table.regions:
        limits = region_limits(table, key)
        assert limits.not_judged == () and limits.notes() == ()
        assert limits.pressure_quasi_static > 0


def test_a_null_transient_pressure_limit_forbids_the_contact_and_gives_no_safe_speed(tmp_path):
    # null: transient contact not permissible on that area. The speed limit is 0 (no speed
    # is safe), not the force limit's speed as if pressure had no limit.
    table_file = tmp_path / "no_transient_pressure.yaml"
    table_file.write_text(FORCE_ONLY + "        pressure: {palm: {quasi_static: 260, "
                          "transient: null}}\n")
    limits = region_limits(load_body_regions(table_file), "hand", "lab_force")
    assert limits.not_judged == () and limits.pressure_transient is None
    diagram = ROOT / "diagrams/human_contact.yaml"
    d = load(diagram, variant="stop", set={"human.regions": str(table_file),
                                           "trajectory.durations": [1.28],
                                           "solver.t_end": 1.0})
    result = assess(d, d.simulate(), limit_set="lab_force")
    assert result.speed.v_iso == 0 and result.speed.v_arm == 0 and result.speed.v_max == 0
    assert result.speed.v_contact > 0 and not result.passed
    assert "transient pressure: contact not permissible" in result.summary()
