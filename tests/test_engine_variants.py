"""Variants, disabled blocks, --set overrides and subsystems, against closed forms.

tests/diagrams/lag_outer.yaml: a Constant c drives a lag subsystem (lag_inner.yaml,
y' = k (u - y)) whose output is scaled by 10, so y(t) = c + (y0 - c) exp(-k t).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import diagram, hrisim_cli, line_containing

from hrisim.core.diagram import load
from hrisim.core.errors import DiagramError


def lag(t, c, k, y0=0.0):
    return c + (y0 - c) * np.exp(-k * t)


def run(variant=None, set=None):
    return load(diagram("lag_outer.yaml"), variant=variant, set=set).simulate()


def assert_lag(res, c, k, y0=0.0, scale=10.0):
    y = lag(res.time, c, k, y0)
    np.testing.assert_allclose(res["sub.int.out"][:, 0], y, rtol=0, atol=1e-7)
    np.testing.assert_allclose(res["sub.y"][:, 0], y, rtol=0, atol=1e-7)
    np.testing.assert_allclose(res["scale.out"][:, 0], scale * y, rtol=0, atol=1e-6)
    np.testing.assert_allclose(res["src.y"][:, 0], c, rtol=0, atol=0)


def test_defaults():
    assert_lag(run(), c=3.0, k=2.0)


def test_variant_changes_parameters_inside_and_outside_the_subsystem():
    assert_lag(run("fast"), c=2.0, k=5.0)


def test_set_wins_over_the_variant():
    assert_lag(run("fast", ["sub.gain.k=1.0"]), c=2.0, k=1.0)
    assert_lag(run("fast", {"src.value": 7.0}), c=7.0, k=5.0)


def test_set_reaches_inside_a_subsystem():
    assert_lag(run(set=["sub.int.x0=1.0"]), c=3.0, k=2.0, y0=1.0)
    assert_lag(run(set={"sub.gain.k": "4"}), c=3.0, k=4.0)


def test_disabled_block_reads_zero():
    res = run("quiet")
    np.testing.assert_array_equal(res["scale.out"][:, 0], 0.0)
    np.testing.assert_allclose(res["sub.y"][:, 0], lag(res.time, 3.0, 2.0), atol=1e-7)


def test_disabled_source_silences_what_it_drives():
    res = run("no_source")
    for name in ("src.y", "sub.y", "scale.out"):
        np.testing.assert_array_equal(res[name][:, 0], 0.0)


def test_disable_from_a_variant_shows_in_check():
    result = hrisim_cli("check", diagram("lag_outer.yaml"), "--variant", "quiet")
    assert result.exit_code == 0
    line = next(x for x in result.stdout.splitlines() if x.strip().startswith("scale "))
    assert "DISABLED" in line
    assert "variant quiet" in result.stdout


def test_hierarchical_names():
    d = load(diagram("lag_outer.yaml"))
    assert set(d.blocks) == {"src", "sub.err", "sub.gain", "sub.int", "scale"}
    res = d.simulate()
    assert "sub.int.out" in res.signals
    assert res["sub.y"] is res["sub.int.out"]  # the exported port names the inner output


def test_subsystem_parameters_given_on_the_subsystem_block(write):
    inner = diagram("lag_inner.yaml")
    path = write("outer.yaml", f"""
        blocks:
          src: {{type: Constant, value: 1.0}}
          lag: {{type: Subsystem, diagram: {inner}, gain.k: 8.0, int.x0: 0.5}}
        connections:
          - src.y -> lag.u
        log: [lag.y]
        solver: {{t_end: 0.5, log_step: 10 ms, rtol: 1e-10, atol: 1e-12}}
        """)
    res = load(path).simulate()
    np.testing.assert_allclose(res["lag.y"][:, 0], lag(res.time, 1.0, 8.0, 0.5), atol=1e-7)
    res = load(path, set=["lag.gain.k=2"]).simulate()  # --set wins over the block's value
    np.testing.assert_allclose(res["lag.y"][:, 0], lag(res.time, 1.0, 2.0, 0.5), atol=1e-7)


def test_two_instances_of_one_subsystem_are_independent(write):
    inner = diagram("lag_inner.yaml")
    path = write("outer.yaml", f"""
        blocks:
          src: {{type: Constant, value: 1.0}}
          a: {{type: Subsystem, diagram: {inner}, gain.k: 1.0}}
          b: {{type: Subsystem, diagram: {inner}, gain.k: 3.0}}
        connections:
          - src.y -> a.u
          - a.y -> b.u
        log: [a.y, b.y]
        solver: {{t_end: 2.0, log_step: 10 ms, rtol: 1e-10, atol: 1e-12}}
        """)
    res = load(path).simulate()
    t, p, q = res.time, 1.0, 3.0
    np.testing.assert_allclose(res["a.y"][:, 0], 1 - np.exp(-p * t), atol=1e-7)
    series = 1 - (q * np.exp(-p * t) - p * np.exp(-q * t)) / (q - p)
    np.testing.assert_allclose(res["b.y"][:, 0], series, atol=1e-7)
    assert {"a.int", "b.int"} <= set(load(path).blocks)


def test_unknown_exported_port_is_reported(write):
    inner = diagram("lag_inner.yaml")
    path = write("outer.yaml", f"""
        blocks:
          src: {{type: Constant, value: 1.0}}
          lag: {{type: Subsystem, diagram: {inner}}}
        connections:
          - src.y -> lag.uu
        """)
    with pytest.raises(DiagramError) as info:
        load(path)
    (p,) = [p for p in info.value.problems if "lag.uu" in str(p)]
    assert p.line == line_containing(path, "lag.uu") and "'u'" in p.fix


def test_nested_subsystems_two_levels_deep():
    d = load(diagram("lag_nested.yaml"))
    assert {"pair.first.int", "pair.second.int"} <= set(d.blocks)
    res = d.simulate()
    t, p, q = res.time, 1.0, 3.0
    np.testing.assert_allclose(res["pair.first.int.out"][:, 0], 1 - np.exp(-p * t), atol=1e-7)
    np.testing.assert_allclose(res["pair.mid"][:, 0], 1 - np.exp(-p * t), atol=1e-7)
    series = 1 - (q * np.exp(-p * t) - p * np.exp(-q * t)) / (q - p)
    np.testing.assert_allclose(res["out.out"][:, 0], series, atol=1e-7)
    q = 5.0
    res = load(diagram("lag_nested.yaml"), set=["pair.second.gain.k=5"]).simulate()
    series = 1 - (q * np.exp(-p * t) - p * np.exp(-q * t)) / (q - p)
    np.testing.assert_allclose(res["pair.second.int.out"][:, 0], series, atol=1e-7)


def test_variant_names_that_yaml_reads_as_booleans(write):
    path = write("v.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
        variants:
          off: {c.value: 0.0}
        """)
    result = hrisim_cli("check", path)
    assert result.exit_code in (0, 2)
    assert "Traceback" not in result.output
    result = hrisim_cli("check", path, "--variant", "of")
    assert result.exit_code == 2


@pytest.mark.parametrize("method", ["scipy", "cvodes", "rk4", "casadi-rk4"])
def test_disabled_integrator_reads_zero_and_does_not_integrate(write, method):
    path = write("dis.yaml", """
        blocks:
          c: {type: Constant, value: 2.0}
          i: {type: Integrator, x0: 5.0}
          g: {type: Gain, k: 3.0}
        connections:
          - c.y -> i.in
          - i.out -> g.in
        log: [i.out, g.out]
        variants:
          frozen: {disable: [i]}
        solver: {t_end: 1.0, log_step: 0.1}
        """)
    res = load(path, variant="frozen").simulate(method=method)
    np.testing.assert_array_equal(res["i.out"][:, 0], 0.0)
    np.testing.assert_array_equal(res["g.out"][:, 0], 0.0)
    res = load(path).simulate(method=method)
    np.testing.assert_allclose(res["g.out"][:, 0], 3 * (5 + 2 * res.time), atol=1e-9)
