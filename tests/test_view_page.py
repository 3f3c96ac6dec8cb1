"""``hrisim view``: the min/max envelope keeps spikes and bounds, the page is self-contained,
names every signal in its legend, shows the manifest and says that it decimates."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hrisim.cli import main
from hrisim.view.decimate import MAX_BUCKETS, envelope


def test_a_single_sample_spike_survives_decimation():
    t = np.linspace(0, 60, 60_001)
    y = np.zeros((len(t), 2))
    y[12_345, 0], y[40_000, 1] = 5.0, -3.0
    td, yd = envelope(t, y)
    assert td.shape == (2 * MAX_BUCKETS,) and yd.shape == (2 * MAX_BUCKETS, 2)
    assert td.dtype == yd.dtype == np.float32
    assert yd[:, 0].max() == 5.0 and yd[:, 1].min() == -3.0
    at = td[np.argmax(yd[:, 0])]
    assert abs(at - t[12_345]) <= 60 / MAX_BUCKETS  # within its own bucket
    assert np.all(np.diff(td) >= 0)


def test_envelope_is_the_bucket_min_and_max_in_order():
    rng = np.random.default_rng(3)
    t = np.arange(8000) * 1e-3
    y = rng.normal(size=(8000, 3))
    td, yd = envelope(t, y, buckets=1000)
    buckets = y.reshape(1000, 8, 3)  # 8 samples per bucket
    low, high = buckets.min(axis=1), buckets.max(axis=1)
    pairs = yd.reshape(1000, 2, 3)
    np.testing.assert_array_equal(np.sort(pairs, axis=1)[:, 0], low.astype(np.float32))
    np.testing.assert_array_equal(np.sort(pairs, axis=1)[:, 1], high.astype(np.float32))
    low_first = buckets.argmin(axis=1) <= buckets.argmax(axis=1)
    np.testing.assert_array_equal(pairs[:, 0] == low.astype(np.float32), low_first)
    np.testing.assert_array_equal(td.reshape(1000, 2),
                                  t.reshape(1000, 8)[:, [0, 7]].astype(np.float32))


def test_short_runs_are_kept_whole():
    t = np.linspace(0, 1, 101)
    td, yd = envelope(t, np.sin(t))
    np.testing.assert_array_equal(yd[:, 0], np.sin(t).astype(np.float32))


def _write_run(path: Path, time, signals: dict, units: dict):
    path.mkdir()
    np.savez(path / "signals.npz", time=time, **signals)
    header = ["time (s)"] + [f"{n}[{i}] ({units[n]})" for n, v in signals.items()
                             for i in range(v.shape[1])]
    (path / "signals.csv").write_text(",".join(header) + "\n")
    (path / "manifest.json").write_text(json.dumps(
        {"status": "ok", "variant": path.name, "seeds": {"noise": 7},
         "parameters": {"pd.Kp": 18}, "versions": {"numpy": np.__version__}}))


@pytest.fixture
def long_runs(tmp_path):
    """Two 60 s runs logged at 1 kHz, 24 columns in 8 signals, one with a spike."""
    t = np.linspace(0, 60, 60_001)
    signals = {f"block{j}.out": np.sin(t[:, None] * (j + 1) + np.arange(3)) for j in range(8)}
    _write_run(tmp_path / "first", t, signals, {n: "rad" for n in signals})
    spiked = {n: v.copy() for n, v in signals.items()}
    spiked["block3.out"][30_000, 1] += 40.0
    _write_run(tmp_path / "second", t, spiked, {n: "rad" for n in signals})
    return tmp_path / "first", tmp_path / "second"


def _plotly_js_size() -> int:
    import plotly

    return (Path(plotly.__file__).parent / "package_data" / "plotly.min.js").stat().st_size


def test_page_is_self_contained_and_shows_signals_differences_and_manifest(long_runs,
                                                                           tmp_path):
    out = tmp_path / "view.html"
    result = CliRunner().invoke(main, ["view", *map(str, long_runs), "-o", str(out)])
    assert result.exit_code == 0, result.output
    page = out.read_text()
    assert not re.search(r"<script[^>]+src=", page)  # nothing fetched: plotly.js is inline
    assert not re.search(r"<link[^>]+href=", page)
    assert page.count("Plotly.newPlot") == 2  # the signals and the differences
    for j in range(8):
        assert f'"legendgroup":"block{j}.out"' in page
    assert "Differences from first (first)" in page
    assert "min/max envelope" in page and "60001 samples → 4000 points per trace" in page
    assert "&quot;noise&quot;: 7" in page  # the manifest beside the plots
    # 2 runs x 24 traces + 24 differences of 4000 float32 points: a few MB beyond plotly.js
    assert len(page.encode()) - _plotly_js_size() < 4e6


def test_view_refuses_a_failed_run(tmp_path):
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "manifest.json").write_text('{"status": "failed", "error": "boom"}')
    for name in ("signals.npz", "signals.csv"):
        (tmp_path / "bad" / name).write_text("")
    result = CliRunner().invoke(main, ["view", str(tmp_path / "bad"), "-o",
                                       str(tmp_path / "v.html")])
    assert result.exit_code == 2 and "'failed'" in result.output
    assert not (tmp_path / "v.html").exists()
