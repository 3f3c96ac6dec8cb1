"""The command line: listing block types, showing one, drawing a diagram."""

from __future__ import annotations

import re

import pytest
from conftest import diagram, hrisim_cli

from hrisim.core.registry import block_types


def test_blocks_lists_every_type():
    result = hrisim_cli("blocks")
    assert result.exit_code == 0
    listed = {line.split()[0] for line in result.stdout.splitlines()
              if line and not line[0].isspace()}
    assert set(block_types()) <= listed
    for name in ("Integrator", "Gain", "Sum", "TransferFunction", "ZeroOrderHold", "UnitDelay",
                 "RateLimiter", "Step", "Ramp", "Sine", "Constant", "NoiseSource",
                 "PythonFunction"):
        assert name in listed


def test_blocks_shows_one_type():
    result = hrisim_cli("blocks", "Gain")
    assert result.exit_code == 0
    out = result.stdout
    assert out.startswith("Gain: ")
    assert "Inputs: in" in out and "Outputs: out" in out  # plain text, no RST markup
    assert re.search(r"^  k +- +\(required\) ", out, re.MULTILINE)
    assert "symbolic: yes" in out


def test_blocks_shows_units_and_defaults():
    out = hrisim_cli("blocks", "ZeroOrderHold").stdout
    rows = {line.split()[0]: line.split()[1:3] for line in out.split("parameters:")[1]
            .splitlines()[3:] if line.startswith("  ")}
    assert rows["period"][0] == "s" and rows["offset"] == ["s", "0.0"]


def test_blocks_of_an_unknown_type():
    result = hrisim_cli("blocks", "Gian")
    assert result.exit_code == 2
    assert "did you mean 'Gain'?" in result.stderr


@pytest.mark.parametrize("suffix, magic", [(".png", b"\x89PNG\r\n\x1a\n"), (".svg", b"<svg")])
def test_graph_writes_a_picture(tmp_path, suffix, magic):
    out = tmp_path / f"x{suffix}"
    result = hrisim_cli("graph", diagram("lag_outer.yaml"), "-o", out)
    assert result.exit_code == 0, result.output
    data = out.read_bytes()
    assert len(data) > 1000
    assert data.startswith(magic) if suffix == ".png" else magic in data[:2000]
    if suffix == ".svg":
        assert data.rstrip().endswith(b"</svg>")


def test_graph_of_a_multirate_diagram(tmp_path):
    out = tmp_path / "m.svg"
    assert hrisim_cli("graph", diagram("multirate.yaml"), "-o", out).exit_code == 0
    assert out.stat().st_size > 1000


def test_graph_refuses_other_formats(tmp_path):
    result = hrisim_cli("graph", diagram("msd.yaml"), "-o", tmp_path / "x.pdf")
    assert result.exit_code == 2
    assert not (tmp_path / "x.pdf").exists()


def test_graph_of_an_invalid_diagram_exits_2(tmp_path, write):
    path = write("bad.yaml", """
        blocks:
          g: {type: Gian}
        """)
    result = hrisim_cli("graph", path, "-o", tmp_path / "x.svg")
    assert result.exit_code == 2
    assert f"{path}:2: " in result.stderr


def test_run_of_a_missing_file_exits_2(tmp_path):
    result = hrisim_cli("run", tmp_path / "nothere.yaml", "--out", tmp_path / "o")
    assert result.exit_code == 2
    assert "file not found" in result.stderr
    assert not (tmp_path / "o").exists()


def test_run_with_method_and_t_end_options(tmp_path):
    out = tmp_path / "o"
    result = hrisim_cli("run", diagram("msd.yaml"), "--out", out, "--method", "casadi-rk4",
                        "--t-end", "0.5 s", "--step", "1 ms")
    assert result.exit_code == 0, result.output
    assert "501 samples to t = 0.5 s with casadi-rk4" in result.stdout


def test_run_with_a_bad_method_exits_2(tmp_path):
    result = hrisim_cli("run", diagram("msd.yaml"), "--out", tmp_path / "o", "--method", "rk5")
    assert result.exit_code == 2
    assert "'rk5' is not a method" in result.stderr


def test_a_bad_end_time_is_refused_before_anything_runs(tmp_path):
    out = tmp_path / "never"
    result = hrisim_cli("run", diagram("msd.yaml"), "--t-end", "abc", "--out", out)
    assert result.exit_code == 2 and "--t-end abc" in result.output
    assert not out.exists()
