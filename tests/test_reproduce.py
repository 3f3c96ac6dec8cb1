"""`hrisim reproduce`: every report figure is produced, with figures of merit that agree with
what the scenarios must show."""

import html
import json
import re

import numpy as np
import pytest
from click.testing import CliRunner

from hrisim.cli import main
from hrisim.report.beyond import scenarios
from hrisim.report.scenarios import FIGURES


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report"
    result = CliRunner().invoke(main, ["reproduce", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out, json.loads((out / "summary.json").read_text())


def by_figure(summary, number):
    return next(f for f in summary[1]["figures"] if f["figure"] == number)


def test_every_figure_is_drawn_and_listed(summary):
    out, data = summary
    page = (out / "index.html").read_text()
    assert [f["figure"] for f in data["figures"]] == [f.number for f in FIGURES]
    for row in data["figures"]:
        assert (out / row["image"]).stat().st_size > 10_000
        assert f"id='fig{row['figure']}'" in page
    assert (out / "reactions.png").exists() and "Collision reactions" in page


def test_figures_of_merit(summary):
    assert np.allclose(by_figure(summary, "13b")["merits"]["final_x_axes_m"], [0, 1], atol=1e-3)
    assert by_figure(summary, "7")["merits"]["final_error_deg"] < 0.01
    # zeta = 1: no joint passes its target but q3, by 5.6 deg of the 70 deg move (8 %)
    percent = by_figure(summary, "9")["merits"]["overshoot_of_move_joints_%"]
    assert max(percent[:2]) < 1.0 and 7.0 < percent[2] < 9.0
    assert by_figure(summary, "6")["merits"]["settling_2%_s"] is None  # not settled in 10 s
    assert by_figure(summary, "14")["merits"]["final_m_kin"] < 0.02
    assert by_figure(summary, "15")["merits"]["final_m_kin"] > 0.08
    clean = by_figure(summary, "16")["merits"]
    assert clean["false_alarms"] == 0 and clean["max_residual_of_threshold_%"] < 1e-6
    noisy = [by_figure(summary, n)["merits"]["residual_std_joints_Nm"][0]
             for n in ("19", "18", "17")]  # K_I = 1, 10, 100
    assert noisy[0] < noisy[1] < noisy[2]


def test_every_reaction_ends_with_less_force_than_none(summary):
    rows = {r["strategy"]: r for r in summary[1]["reactions"]["rows"]}
    for strategy in ("stop", "gravity", "reflex", "retract"):
        assert rows[strategy]["final_force_N"] < rows["none"]["final_force_N"]
        assert rows[strategy]["detection_after_contact_s"] is not None


def test_the_contact_table_judges_every_strategy_region_and_speed(summary):
    out, data = summary
    table = data["contact_safety"]
    rows = table["rows"]
    assert {(r["strategy"], r["region"], r["commanded_speed_m_s"]) for r in rows} == {
        (s, g, v) for s in ("none", "stop", "gravity", "reflex", "retract")
        for g in ("hand", "chest") for v in (0.25, 0.5)}
    assert "Is the contact safe for the person?" in (out / "index.html").read_text()
    for row in rows:
        margins = [row[f"{q}_%"] for q in ("force", "pressure")]
        assert row["passed"] == (max(margins) <= 100)
        assert row["v_max_iso_m_s"] > 0 and row["v_max_arm_m_s"] > 0
    # the first impact of a braking arm on the hand: the Annex A model's peak force
    # v sqrt(m_u k) against F_max, i.e. v_contact / v_max(m_u), is what the simulation gives
    for row in rows:
        if row["strategy"] == "stop" and row["region"] == "hand":
            predicted = 100 * row["v_contact_m_s"] / row["v_max_arm_m_s"]
            assert row["force_%"] == pytest.approx(predicted, rel=0.05)


def test_beyond_the_report_judges_the_panda_per_reaction_region_and_contact_speed(summary):
    out, data = summary
    rows = data["beyond"]["contact_safety"]["rows"]
    assert {(r["strategy"], r["region"], r["commanded_speed_m_s"]) for r in rows} == {
        (s, g, v) for s in ("none", "stop", "gravity", "reflex", "retract")
        for g in ("hand", "forearm", "chest") for v in (0.25, 0.5)}
    assert "Is the contact safe on the Panda?" in (out / "index.html").read_text()
    m_r = 16.062132 / 2  # kg: the Panda's moving mass over 2, no payload
    for row in rows:
        assert row["passed"] == (max(row["force_%"], row["pressure_%"]) <= 100)
        # the speed set is the speed at the contact
        assert row["v_contact_m_s"] == pytest.approx(row["commanded_speed_m_s"], rel=0.02)
        stiffness = {"hand": 75e3, "forearm": 40e3, "chest": 25e3}[row["region"]]
        f_max = {"hand": 280, "forearm": 320, "chest": 240}[row["region"]]  # N, 1 cm^2
        assert row["v_max_iso_m_s"] == pytest.approx(f_max / np.sqrt(m_r * stiffness),
                                                     rel=1e-6)
        assert row["v_max_arm_m_s"] > row["v_max_iso_m_s"]  # m_u (about 1.9 kg) < m_R
        # braking: the flange's impact, v sqrt(m_u k), is the least of the peak; the
        # impedance's push until the monitor trips and the rest of the arm add up to 16 %
        if row["strategy"] == "stop" and row["region"] == "hand":
            predicted = 100 * row["v_contact_m_s"] / row["v_max_arm_m_s"]
            assert predicted < row["force_%"] < 1.2 * predicted



def test_the_panda_contacts_again_with_saturating_motors(summary):
    """The same 30 runs with motors clipped at their rating: a run whose command stayed
    within the rating gives the ideal motors' row, the clip column is where the ideal
    run's torque went past its rating, and the page names every verdict that changes."""
    out, data = summary
    ideal = {(r["strategy"], r["region"], r["commanded_speed_m_s"]): r
             for r in data["beyond"]["contact_safety"]["rows"]}
    table = data["beyond"]["contact_safety_saturated"]
    assert table["torque_limits"] == [87, 87, 87, 87, 12, 12, 12]
    assert {(r["strategy"], r["region"], r["commanded_speed_m_s"]) for r in table["rows"]} \
        == set(ideal)
    changed = []
    for row in table["rows"]:
        before = ideal[(row["strategy"], row["region"], row["commanded_speed_m_s"])]
        if "tau[" not in before["past_rated"]:  # the command stayed within the rating
            assert row["clipped"] == "none" and row == {**before, "clipped": "none"}
        else:
            assert row["clipped"] != "none"
        if row["passed"] != before["passed"]:
            changed.append(f"{row['strategy']} {row['region']} "
                           f"{row['commanded_speed_m_s']:g} m/s")
    page = html.unescape((out / "index.html").read_text())
    assert "The same contacts with motors that saturate at their rating" in page
    assert all(c in page for c in changed)
    assert f"{len(changed)} of the verdicts change" in page or (
        not changed and "No verdict changes." in page)

def _signals(out, number):
    path = out / f"fig{number}" / "signals.csv"
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


def test_overshoot_and_tail_error_agree_with_the_signals_written_next_to_the_page(summary):
    out, _ = summary
    header, data = _signals(out, "13")
    x = data[:, [i for i, h in enumerate(header) if h.startswith("robot.x[")]]
    # x starts below its target 0.5 and passes it; y starts below 0.5 too
    expected_mm = 1e3 * (x.max(axis=0) - 0.5)
    assert by_figure(summary, "13")["merits"]["overshoot_axes_mm"] == \
        pytest.approx(expected_mm, abs=1e-6)
    header, data = _signals(out, "3")
    assert header[:4] == ["time (s)"] + [f"robot.q[{i}] (rad)" for i in range(3)]
    t = data[:, 0]
    q = data[:, [i for i, h in enumerate(header) if h.startswith("robot.q[")]]
    hanging = np.array([-np.pi / 2, 0, 0])
    worst = np.max(np.abs(q[t >= t[-1] - 1.0] - hanging)) / np.max(np.abs(q[0] - hanging))
    assert by_figure(summary, "3")["merits"]["tail_error_%"] == pytest.approx(100 * worst)


FLAGGED = {  # figure: the figure of merit whose claim the simulation contradicts
    "3": "tail_error_%", "13": "max_overshoot_of_move_%", "14": "final_over_peak_m_kin_%"}


def test_the_page_flags_exactly_the_claims_the_simulation_contradicts(summary):
    out, data = summary
    page = (out / "index.html").read_text()
    for row in data["figures"]:
        failed = [c["metric"] for c in row["claims"] if not c["holds"]]
        assert row["claims"], f"figure {row['figure']} checks no claim"
        assert failed == ([FLAGGED[row["figure"]]] if row["figure"] in FLAGGED else []), \
            row["figure"]
    assert page.count("DIFFERS, misses by") == len(FLAGGED)
    # fig. 13: x passes the target by 76.4 mm in a move of 1452 mm
    assert "largest overshoot of any axis, of the size of the move = 5.3 % (needs ≤ 5 %): " \
        "DIFFERS, misses by 0.3 %" in page
    assert "final m_kin, of its largest value = 12.0 % (needs ≤ 2 %)" in page
    assert "CANNOT BE CHECKED" not in page  # every claim is one the runs define
    assert not re.search(r"needs [≤≥<>] [-0.]*0(\.0*)? ", page.replace("needs ≤ 0 ", "")), \
        "a threshold rounded to zero"


def test_the_page_is_rounded_and_links_picture_yaml_and_signals(summary):
    out, data = summary
    page = (out / "index.html").read_text()
    assert "None" not in page and not re.search(r"-0\.0+(?![0-9])", page)
    assert not re.search(r"\d\.\d{6,}", page), "unrounded number on the page"
    assert "not settled" in page and "overshoot" in page and "figures of merit are defined" in page
    for row in data["figures"]:
        for link in row["files"].values():
            assert (out / link).stat().st_size > 200 and f"'{link}'" in page


def test_every_scenario_has_a_small_animation_of_its_arm_from_the_logged_q(summary):
    from PIL import Image

    from hrisim.report.scenarios import ARM_FPS, ARM_SIZE
    from hrisim.view.animate import to_pixels
    from hrisim.view.arm import find_arm
    from hrisim.view.rundir import read_run

    out, data = summary
    page = (out / "index.html").read_text()
    for row in data["figures"]:
        gif = Image.open(out / row["files"]["animation"])
        run = read_run(out / f"fig{row['figure']}")
        assert gif.size == (ARM_SIZE, ARM_SIZE)
        assert gif.n_frames == round(run.time[-1] * ARM_FPS) + 1  # one per 1/ARM_FPS s
        arm = find_arm(run)
        gif.seek(gif.n_frames - 1)
        picture = np.asarray(gif.convert("RGB")).astype(int)
        points = to_pixels(arm.frames(arm.q[-1])[0], arm.reach, ARM_SIZE)
        for x, y in np.round((points[:-1] + points[1:]) / 2).astype(int):  # link middles
            near = picture[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3)  # a thin line: 1 px off
            assert (near == (31, 119, 180)).all(axis=1).any(), (row["figure"], x, y)
    reactions = data["reactions"]["animations"]
    assert list(reactions) == ["none", "stop", "gravity", "reflex", "retract"]
    for path in reactions.values():
        assert f"src='{path}'" in page and (out / path).stat().st_size < 100_000


def test_beyond_the_report_runs_the_panda_and_ur5_scenarios_and_every_claim_holds(summary):
    out, data = summary
    page = (out / "index.html").read_text()
    beyond = data["beyond"]
    assert "id='beyond'" in page and "Panda collision reactions" in page
    assert [r["figure"] for r in beyond["scenarios"]] == [f.number for f in scenarios()]
    for row in beyond["scenarios"]:
        assert row["claims"] and all(c["holds"] for c in row["claims"]), row["figure"]
        assert (out / row["image"]).stat().st_size > 10_000
        assert f"id='fig{row['figure']}'" in page
        assert row["files"]["animation"], row["figure"]  # the spatial arm is animated too
        for link in row["files"].values():
            assert (out / link).stat().st_size > 200 and f"'{link}'" in page
    rows = {r["strategy"]: r for r in beyond["reactions"]["rows"]}
    assert rows["none"]["final_force_N"] > 10
    for strategy in ("stop", "gravity", "reflex", "retract"):
        assert rows[strategy]["final_force_N"] == 0
        assert 0 < rows[strategy]["detection_after_contact_s"] < 0.01


def test_overshoot_of_the_move_agrees_with_the_signals_and_the_design_model(summary):
    out, _ = summary
    header, data = _signals(out, "13")
    x = data[:, [i for i, h in enumerate(header) if h.startswith("robot.x[")]]
    move = np.linalg.norm(x[0] - 0.5)  # about 1.45 m, from [0.28, -0.94] to [0.5, 0.5]
    assert 1.4 < move < 1.5
    assert by_figure(summary, "13")["merits"]["overshoot_of_move_axes_%"][0] == \
        pytest.approx(100 * (x[:, 0].max() - 0.5) / move)
    # zeta = 1 (fig. 9) and zeta = 3 (fig. 8): joint 3 passes its target once, and the
    # linear design model, whose every mode has zeta >= 1, does the same from the same start
    for number in ("8", "9"):
        m = by_figure(summary, number)["merits"]
        assert m["design_oscillating_modes"] == 0 and m["target_crossings_joints"] == [0, 0, 1]
        assert m["max_overshoot_of_move_%"] == \
            pytest.approx(m["design_overshoot_of_move_%"], abs=0.5)


def test_the_observer_gains_are_compared_on_rise_time_and_noise(summary):
    out, data = summary
    # the residual's first-order lag r' = K_I (tau_ext - r): 10-90 % in ln 9 / K_I
    for number, gain in (("16", 10), ("17", 100), ("18", 10)):
        assert by_figure(summary, number)["merits"]["residual_rise_time_s"] == \
            pytest.approx(np.log(9) / gain, rel=0.06)
    noisy = by_figure(summary, "17")
    assert noisy["merits"]["tripped_before_contact"] and noisy["merits"]["false_alarms"] > 0
    assert "detection_delay_s" not in noisy["merits"]
    assert {c["metric"] for c in noisy["claims"]} == {"residual_rise_time_s",
                                                      "noise_of_threshold_%"}
    assert all(c["than"] == "18" and c["holds"] for c in noisy["claims"])
    page = html.unescape((out / "index.html").read_text())
    section = page.split("id='fig17'")[1].split("id='fig18'")[0]
    assert "detection delay after contact" not in section  # no 0 s delay listed or passed
    assert "needs < figure 18's 0.222 s" in section


def test_each_run_shows_the_picture_of_its_own_variant(summary):
    out, data = summary
    rows = data["figures"] + data["beyond"]["scenarios"]
    pictures = {(r["diagram"], r["variant"]): r["files"]["picture"] for r in rows}
    assert len(set(pictures.values())) == len(pictures)
    svg = {r["figure"]: (out / r["files"]["picture"]).read_text() for r in data["figures"]}
    assert "#dddddd" in svg["7b"] and "#dddddd" not in svg["7"]  # gravity compensation off
    assert "#dddddd" in svg["16"] and all("#dddddd" not in svg[n] for n in ("17", "18", "19"))


def test_the_tables_have_headers_people_read(summary):
    out, _ = summary
    page = (out / "index.html").read_text()
    heads = re.findall(r"<th>([^<]*)</th>", page)
    assert "commanded speed (m/s)" in heads and "largest contact force (N)" in heads
    assert not [h for h in heads if re.fullmatch(r"\w+_\w+", h)], "a column named by its key"
    assert "N*m" in page and not re.search(r"\bN m\b", page)  # torque is spelt N*m


def test_the_scenarios_give_the_same_rows_and_signals_in_a_pool_with_a_progress_line(
        tmp_path, capsys):
    from hrisim.report.parts import parts, run_parts
    from hrisim.report.scenarios import DIAGRAMS

    todo = [p for p in parts(DIAGRAMS) if p[0] == "figures"
            and {FIGURES[i].diagram for i in p[1]} & {"free_fall", "gravity_compensation"}]
    assert sum(len(p[1]) for p in todo) == 3  # figs. 3, 3b and 4
    alone, pooled = tmp_path / "alone", tmp_path / "pooled"
    alone.mkdir(), pooled.mkdir()
    rows = [run_parts(todo, DIAGRAMS, out, workers, progress=workers == 2)
            for out, workers in ((alone, 1), (pooled, 2))]
    progress = capsys.readouterr().err
    assert "reproduce: 100%" in progress and "3/3" in progress  # the pool's run, counted
    for part in todo:
        for i in part[1]:
            a, b = (dict(r[part][i]) for r in rows)
            a.pop("run_time_s"), b.pop("run_time_s")
            assert a == b  # figures of merit, observations, files
            signals = a["files"]["signals"]
            assert (alone / signals).read_bytes() == (pooled / signals).read_bytes()


def test_beyond_the_report_names_every_joint_speed_past_the_urdf_limit(summary):
    """The page lists exactly the joints whose logged speed passes the velocity limit of the
    URDF file, read here with ElementTree from the signals written next to the page."""
    import csv
    import xml.etree.ElementTree as ET
    from pathlib import Path

    import hrisim.blocks.robot as robot

    urdf = Path(robot.__file__).parent / "robots" / "panda.urdf"
    limits = [float(j.find("limit").get("velocity")) for j in ET.parse(urdf).iter("joint")
              if j.get("type") in ("revolute", "prismatic") and j.find("limit") is not None]
    out, data = summary
    page = html.unescape((out / "index.html").read_text())
    checked = 0
    for row in data["beyond"]["scenarios"]:
        if not row["diagram"].startswith("panda/"):
            continue
        with open(out / row["files"]["signals"], newline="") as f:
            table = list(csv.DictReader(f))
        columns = [f"robot.qdot[{k}] (rad/s)" for k in range(7)]
        if columns[0] not in table[0]:
            continue
        peaks = [max(abs(float(r[c])) for r in table) for c in columns]
        past = {k for k in range(7) if peaks[k] > limits[k]}
        named = {int(m) for text in row["rated_limits"]["exceeded"]
                 for m in re.findall(r"^robot\.qdot\[(\d+)\]", text)}
        assert named == past, row["figure"]
        for text in row["rated_limits"]["exceeded"]:
            assert text in page
        checked += 1
    assert checked >= 4
    p4 = next(r for r in data["beyond"]["scenarios"] if r["figure"] == "P4")
    assert p4["rated_limits"]["exceeded"]  # the impedance move passes the speed limit


def test_without_the_repositorys_diagrams_reproduce_says_where_they_come_from(
        tmp_path, monkeypatch):
    """An installed wheel holds the package, not the repository's diagrams/."""
    import hrisim.report

    monkeypatch.setattr(hrisim.report, "DIAGRAMS", tmp_path / "site-packages" / "diagrams")
    result = CliRunner().invoke(main, ["reproduce", "--out", str(tmp_path / "report")])
    assert result.exit_code == 2, result.output
    assert "a clone of the repository" in result.output and "--diagrams" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "report").exists()
