"""`hrisim reproduce`: every report figure is produced, with figures of merit that agree with
what the scenarios must show."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from hrisim.cli import main
from hrisim.reproduce import FIGURES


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
    assert np.allclose(by_figure(summary, "13b")["merits"]["final_x_m"], [0, 1], atol=1e-3)
    assert by_figure(summary, "7")["merits"]["final_error_deg"] < 0.01
    assert by_figure(summary, "9")["merits"]["overshoot_%"] == 0.0  # zeta = 1, along e(0)
    assert by_figure(summary, "14")["merits"]["final_m_kin"] < 0.02
    assert by_figure(summary, "15")["merits"]["final_m_kin"] > 0.08
    clean = by_figure(summary, "16")["merits"]
    assert clean["false_alarms"] == 0 and clean["max_residual_before_contact_Nm"] < 1e-6
    noisy = [by_figure(summary, n)["merits"]["residual_std_before_contact_Nm"][0]
             for n in ("19", "18", "17")]  # K_I = 1, 10, 100
    assert noisy[0] < noisy[1] < noisy[2]


def test_every_reaction_ends_with_less_force_than_none(summary):
    rows = {r["strategy"]: r for r in summary[1]["reactions"]["rows"]}
    for strategy in ("stop", "gravity", "reflex", "retract"):
        assert rows[strategy]["final_force_N"] < rows["none"]["final_force_N"]
        assert rows[strategy]["detection_after_contact_s"] is not None
