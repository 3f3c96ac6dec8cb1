"""Every validation error, from a small bad diagram: it names the file, the line and a fix.

Lines are looked up in the diagram text itself (the first line holding the mistake).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import diagram, hrisim_cli, line_containing

from hrisim.core.diagram import load
from hrisim.core.errors import DiagramError


def problems_of(path, **kwargs):
    with pytest.raises(DiagramError) as info:
        load(path, **kwargs)
    problems = info.value.problems
    assert problems
    # the exception text lists every problem as 'file:line: ...' followed by its fix
    text = str(info.value)
    for p in problems:
        assert str(p) in text
    return problems


def find(problems, pattern):
    found = [p for p in problems if re.search(pattern, f"{p.where}: {p.message}")]
    assert found, f"no problem matching {pattern!r} in:\n" + "\n".join(map(str, problems))
    return found[0]


def assert_place(problem, path, needle, start=1):
    line = line_containing(path, needle, start)
    assert (problem.file, problem.line) == (str(path), line), str(problem)
    assert str(problem).startswith(f"{path}:{line}: ")
    assert problem.fix, f"no fix given: {problem}"


MINIMAL = """
    blocks:
      c: {type: Constant, value: 1.0}
      i: {type: Integrator}
    connections:
      - c.y -> i.in
    """


def test_a_valid_diagram_has_no_problems(write):
    load(write("ok.yaml", MINIMAL))


def test_unknown_block_type_suggests_the_closest(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          g:
            type: Gian
            k: 2
        """)
    p = find(problems_of(path), "unknown block type 'Gian'")
    assert_place(p, path, "type: Gian")
    assert "did you mean 'Gain'?" in str(p)
    assert "hrisim blocks" in p.fix


def test_unknown_top_level_key(write):
    path = write("bad.yaml", "descripton: typo\n" + MINIMAL.replace("\n    ", "\n"))
    p = find(problems_of(path), "unknown key 'descripton'")
    assert_place(p, path, "descripton:")
    assert "did you mean 'description'?" in p.fix


def test_unknown_parameter_names_the_valid_ones(write):
    path = write("bad.yaml", """
        blocks:
          s:
            type: Sine
            amp: 2.0
        """)
    p = find(problems_of(path), "unknown parameter 'amp' of Sine")
    assert_place(p, path, "amp: 2.0")
    for valid in ("amplitude", "frequency", "phase", "bias"):
        assert valid in p.fix


def test_unknown_parameter_close_to_a_valid_one(write):
    path = write("bad.yaml", """
        blocks:
          s: {type: Sum, sign: "+-"}
        """)
    p = find(problems_of(path), "unknown parameter 'sign' of Sum")
    assert_place(p, path, "sign:")
    assert "signs" in p.fix


def test_unknown_port(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          i: {type: Integrator}
        connections:
          - c.y -> i.inn
          - c.yy -> i.in
        """)
    problems = problems_of(path)
    p = find(problems, "Integrator 'i' has no input 'inn'")
    assert_place(p, path, "- c.y -> i.inn")
    assert "did you mean 'in'?" in p.fix
    q = find(problems, "Constant 'c' has no output 'yy'")
    assert_place(q, path, "- c.yy -> i.in")
    assert "did you mean 'y'?" in q.fix


def test_output_used_as_input(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          g: {type: Gain, k: 2}
          i: {type: Integrator}
        connections:
          - c.y -> g.in
          - g.in -> i.in
        """)
    p = find(problems_of(path), "Gain 'g' has no output 'in'")
    assert_place(p, path, "- g.in -> i.in")
    assert "'in' is an input" in p.fix


def test_input_driven_twice(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          d: {type: Constant, value: 2.0}
          i: {type: Integrator}
        connections:
          - c.y -> i.in
          - d.y -> i.in
        """)
    problems = problems_of(path)
    assert len(problems) == 1
    p = find(problems, "driven twice")
    assert_place(p, path, "- d.y -> i.in")
    assert f"line {line_containing(path, '- c.y -> i.in')}" in p.message
    assert "Sum" in p.fix


def test_input_left_undriven(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          i: {type: Integrator}
          s: {type: Sum, signs: "+-"}
        connections:
          - c.y -> s.in1
          - s.out -> i.in
        """)
    problems = problems_of(path)
    assert len(problems) == 1
    p = find(problems, r"s\.in2: input is not driven")
    assert_place(p, path, "s: {type: Sum")
    assert "s.in2" in p.fix


def test_size_mismatch(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: [1.0, 2.0, 3.0]}
          i: {type: Integrator, x0: [0, 0]}
        connections:
          - c.y -> i.in
        """)
    p = find(problems_of(path), "size mismatch")
    assert_place(p, path, "- c.y -> i.in")
    assert "3 elements" in p.message and "takes 2" in p.message
    assert "[0:2]" in p.fix


def test_size_mismatch_is_reported_once(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: [1.0, 2.0, 3.0]}
          i: {type: Integrator, x0: [0, 0]}
        connections:
          - c.y -> i.in
        """)
    assert len(problems_of(path)) == 1


def test_parameter_of_the_wrong_shape(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: [1.0, 2.0]}
          g: {type: Gain, k: [1, 2, 3]}
          i: {type: Integrator, x0: [0, 0]}
        connections:
          - c.y -> g.in
          - g.out -> i.in
        """)
    p = find(problems_of(path), "k has 3 elements")
    assert_place(p, path, "g: {type: Gain")
    assert "input has size 2" in p.message
    assert "k" in p.fix


def test_parameter_in_the_wrong_unit(write):
    path = write("bad.yaml", """
        blocks:
          r: {type: Ramp}
          z:
            type: ZeroOrderHold
            period: 2 kg
        connections:
          - r.y -> z.in
        """)
    p = find(problems_of(path), r"z\.period: '2 kg' cannot be expressed in s")
    assert_place(p, path, "period: 2 kg")
    assert " s" in p.fix


def test_period_given_as_a_rate_is_accepted(write):
    path = write("ok.yaml", """
        blocks:
          r: {type: Ramp}
          z: {type: ZeroOrderHold, period: 250 Hz}
        connections:
          - r.y -> z.in
        """)
    assert load(path).blocks["z"].sampling.period == pytest.approx(4e-3, rel=1e-15)


def test_algebraic_loop_lists_the_blocks(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          s: {type: Sum, signs: "+-"}
          g: {type: Gain, k: [[2.0]]}
          h: {type: Gain, k: [[0.5]]}
          i: {type: Integrator}
        connections:
          - c.y -> s.in1
          - h.out -> s.in2
          - s.out -> g.in
          - g.out -> h.in
          - g.out -> i.in
        """)
    problems = problems_of(path)
    assert len(problems) == 1
    p = find(problems, "algebraic loop")
    assert p.file == str(path) and p.line is not None
    blocks = re.search(r"blocks: ([^)]*)\)", p.message).group(1).split(", ")
    assert sorted(blocks) == ["g", "h", "s"]
    assert "Integrator" in p.fix and "UnitDelay" in p.fix


def test_algebraic_loop_of_scalar_blocks(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          s: {type: Sum, signs: "+-"}
          g: {type: Gain, k: 2.0}
          h: {type: Gain, k: 0.5}
          i: {type: Integrator}
        connections:
          - c.y -> s.in1
          - h.out -> s.in2
          - s.out -> g.in
          - g.out -> h.in
          - g.out -> i.in
        """)
    problems = problems_of(path)
    p = find(problems, "algebraic loop")
    assert sorted(re.search(r"blocks: ([^)]*)\)", p.message).group(1).split(", ")) == \
        ["g", "h", "s"]
    assert len(problems) == 1


def test_loop_through_an_integrator_is_not_algebraic():
    load(diagram("msd.yaml"))  # pos -> spring -> acc -> vel -> pos


def test_missing_parameter_file(write):
    path = write("bad.yaml", """
        parameters: [gains_missing.yaml]
        blocks:
          c: {type: Constant, value: 1.0}
        """)
    p = find(problems_of(path), "file not found")
    assert_place(p, path, "parameters:")
    assert "gains_missing.yaml" in p.message


def test_parameter_file_is_applied(write):
    write("gains.yaml", """
        c:
          value: 4.5
        """)
    path = write("ok.yaml", """
        parameters: [gains.yaml]
        blocks:
          c: {type: Constant, value: 1.0}
        """)
    assert float(load(path).blocks["c"].p["value"]) == 4.5


def test_missing_subsystem_diagram(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          sub: {type: Subsystem, diagram: inner_missing.yaml}
        """)
    p = find(problems_of(path), "file not found")
    assert_place(p, path, "sub: {type: Subsystem")
    assert "inner_missing.yaml" in p.message


def test_bad_set_syntax():
    for text, hint in (("pos.x0", "block.param=value"), ("posx0=1", "block.param=value"),
                       ("pos.x0=[1", "[1")):
        with pytest.raises(DiagramError) as info:
            load(diagram("msd.yaml"), set=[text])
        (p,) = info.value.problems
        assert p.file == "<command line>" and p.line is None, str(p)
        assert hint in p.message and p.fix, str(p)
        assert str(p).startswith("<command line>: ")


def test_set_of_an_unknown_block_or_a_bad_value():
    with pytest.raises(DiagramError) as info:
        load(diagram("msd.yaml"), set=["springg.k=3"])
    p = find(info.value.problems, "no block named 'springg'")
    assert p.file == "<command line>" and "did you mean 'spring'?" in p.fix
    with pytest.raises(DiagramError) as info:
        load(diagram("msd.yaml"), set=["spring.k=soft"])
    p = find(info.value.problems, "'soft' is not a number")
    assert p.file == "<command line>" and p.where == "spring.k"


def test_unknown_variant():
    with pytest.raises(DiagramError) as info:
        load(diagram("lag_outer.yaml"), variant="fsat")
    p = find(info.value.problems, "no variant 'fsat'")
    assert "did you mean 'fast'?" in p.fix


def test_unknown_solver_key(write):
    path = write("bad.yaml", MINIMAL + "solver: {methd: rk4}\n")
    p = find(problems_of(path), "unknown key 'methd'")
    assert p.where == "solver.methd" and "did you mean 'method'?" in p.fix


def test_three_mistakes_are_reported_at_once(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          i: {type: Integrator}
          g: {type: Gian, k: 2}
          z: {type: ZeroOrderHold, period: 1 kg}
        connections:
          - c.y -> i.in
          - c.y -> i.in
        """)
    problems = problems_of(path)
    assert len(problems) == 3, "\n".join(map(str, problems))
    assert_place(find(problems, "unknown block type 'Gian'"), path, "type: Gian")
    assert_place(find(problems, "cannot be expressed in s"), path, "1 kg")
    assert_place(find(problems, "driven twice"), path, "- c.y -> i.in",
                 start=line_containing(path, "- c.y -> i.in") + 1)


def test_wired_bad_blocks_give_no_follow_up_problems(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          g: {type: Gian, k: 2}
          s: {type: Sum, signs: "++", gain: 3}
          z: {type: ZeroOrderHold, period: 1 kg}
          i: {type: Integrator}
        connections:
          - c.y -> g.in
          - c.y -> s.in1
          - c.y -> s.in2
          - c.y -> z.in
          - z.out -> i.in
        """)
    problems = problems_of(path)
    assert len(problems) == 3, "\n".join(map(str, problems))


def test_solver_and_log_problems_are_collected_with_the_others(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          i: {type: Integrator}
        connections:
          - c.y -> i.in
          - c.y -> i.in
        log: [i.outt]
        solver: {methd: rk4}
        """)
    problems = problems_of(path)
    assert len(problems) == 3, "\n".join(map(str, problems))


def test_unknown_logged_signal(write):
    path = write("bad.yaml", MINIMAL + "log: [i.outt]\n")
    p = find(problems_of(path), "no signal 'i.outt'")
    assert_place(p, path, "log:")
    assert "did you mean 'i.out'?" in p.message


# -- through the command line -----------------------------------------------------------------
def test_check_of_a_bad_diagram_exits_2_and_prints_file_and_line(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          i: {type: Integrator}
        connections:
          - c.y -> i.inn
        """)
    result = hrisim_cli("check", path)
    assert result.exit_code == 2
    line = line_containing(path, "i.inn")
    assert f"{path}:{line}: " in result.stderr
    assert "did you mean 'in'?" in result.stderr


def test_check_of_a_bad_set_exits_2():
    result = hrisim_cli("check", diagram("msd.yaml"), "--set", "pos.x0")
    assert result.exit_code == 2
    assert "<command line>" in result.stderr and "block.param=value" in result.stderr


def test_check_of_a_valid_diagram_prints_connections_order_and_rates():
    path = diagram("multirate.yaml")
    result = hrisim_cli("check", path)
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "valid (6 blocks, 5 connections)" in out
    for wire in ("src.y", "zoh_fast.in", "zoh_slow.in", "delay.in", "limit.in", "area.in"):
        assert wire in out
    table = [line for line in out.splitlines() if "->" in line]
    assert len(table) == 5
    assert any(re.search(r"zoh_fast\.out\s+->\s+area\.in", line) for line in table)
    assert "execution order" in out
    order = re.findall(r"^\s+\d+\. (\S+)$", out, re.M)
    assert sorted(order) == sorted(["src.y", "zoh_fast.out", "zoh_slow.out", "delay.out",
                                    "limit.out", "area.out"])
    assert re.search(r"zoh_fast\s+ZeroOrderHold\s+discrete, period 0\.001 s", out)
    assert re.search(r"zoh_slow\s+ZeroOrderHold\s+discrete, period 0\.01 s", out)
    assert re.search(r"area\s+Integrator\s+continuous", out)


def test_execution_order_respects_feedthrough():
    result = hrisim_cli("check", diagram("msd.yaml"))
    assert result.exit_code == 0
    order = re.findall(r"^\s+\d+\. (\S+)$", result.stdout, re.M)
    position = {name: i for i, name in enumerate(order)}
    for before, after in (("pos.out", "spring.out"), ("vel.out", "damper.out"),
                          ("spring.out", "acc.out"), ("damper.out", "acc.out")):
        assert position[before] < position[after]


def test_wiring_selected_elements(write):
    path = write("idx.yaml", """
        blocks:
          c: {type: Constant, value: [1.0, 2.0, 3.0]}
          i: {type: Integrator, x0: [0, 0]}
          j: {type: Integrator, x0: [0, 0, 0]}
        connections:
          - c.y[1:3] -> i.in
          - c.y[2] -> j.in[0]
          - c.y[0] -> j.in[1]
          - c.y[-1] -> j.in[2]
        log: [i.out, j.out]
        solver: {t_end: 0.5, log_step: 0.1}
        """)
    res = load(path).simulate(method="rk4")
    np.testing.assert_allclose(res["i.out"][-1], [1.0, 1.5], atol=1e-12)   # 0.5 s * [2, 3]
    np.testing.assert_allclose(res["j.out"][-1], [1.5, 0.5, 1.5], atol=1e-12)


def test_selected_element_out_of_range(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: [1.0, 2.0, 3.0]}
          k: {type: Integrator}
        connections:
          - c.y[5] -> k.in
        """)
    p = find(problems_of(path), "index 5 is out of range for size 3")
    assert_place(p, path, "c.y[5]")


def test_partly_driven_input_names_the_missing_elements(write):
    path = write("bad.yaml", """
        blocks:
          c: {type: Constant, value: 1.0}
          j: {type: Integrator, x0: [0, 0, 0]}
        connections:
          - c.y -> j.in[1]
        """)
    p = find(problems_of(path), r"j\.in: input is not driven \(elements \[0, 2\]\)")
    assert_place(p, path, "j: {type: Integrator")


def test_units_written_against_the_number():
    from hrisim.core.units import parse

    assert parse("2kg", "kg") == 2.0 and parse("1ms", "s") == pytest.approx(1e-3)
    assert parse("1kHz", "s") == pytest.approx(1e-3)
    assert parse("-60deg", "rad") == pytest.approx(-np.pi / 3)
    assert parse("1e-3") == pytest.approx(1e-3)  # an exponent is not a unit
