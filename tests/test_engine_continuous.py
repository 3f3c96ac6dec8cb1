"""Continuous-time diagrams against closed forms, with every solver mode.

Mass-spring-damper x'' + 2 zeta wn x' + wn^2 x = 0 wired from Integrator, Gain and Sum
(tests/diagrams/msd.yaml: k/m = 4, c/m = 0.4, x(0) = 1, v(0) = 0), and a first-order lag
T y' + y = u under a Step (tests/diagrams/lag.yaml: T = 0.25 s, step at 0.3217 s), both as a
TransferFunction and from primitives.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import diagram

from hrisim.core.diagram import load

WN, ZETA = 2.0, 0.1  # sqrt(4), 0.4 / (2 * 2)
T_LAG, T_STEP = 0.25, 0.3217


def msd_exact(t, wn=WN, zeta=ZETA, x0=1.0):
    """Free response of the damped oscillator from x(0) = x0, v(0) = 0."""
    wd = wn * np.sqrt(1 - zeta**2)
    decay = np.exp(-zeta * wn * t)
    x = x0 * decay * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    v = -x0 * wn**2 / wd * decay * np.sin(wd * t)
    return x, v


def lag_exact(t, t_step=T_STEP, tau=T_LAG):
    return np.where(t >= t_step, 1.0 - np.exp(-(t - t_step) / tau), 0.0)


@pytest.fixture(scope="module")
def msd():
    return load(diagram("msd.yaml"))


@pytest.mark.parametrize("method, step", [
    ("scipy", None),        # variable step, rtol 1e-10 / atol 1e-12 from the diagram
    ("cvodes", None),       # same tolerances
    ("rk4", "1 ms"),
    ("rk4", "0.5 ms"),
    ("casadi-rk4", "1 ms"),
])
def test_mass_spring_damper_matches_closed_form(msd, method, step):
    res = msd.simulate(method=method, step=step)
    assert res.method == method
    np.testing.assert_array_equal(res.time, np.arange(10001) / 1000)
    x, v = msd_exact(res.time)
    assert res["pos.out"].shape == (10001, 1)
    assert np.max(np.abs(res["pos.out"][:, 0] - x)) < 1e-6
    assert np.max(np.abs(res["vel.out"][:, 0] - v)) < 1e-6


def test_mass_spring_damper_uses_the_diagram_tolerances(msd):
    assert (msd.settings.rtol, msd.settings.atol) == (1e-10, 1e-12)
    assert msd.settings.t_end == 10.0 and msd.settings.log_step == 1e-3


def test_euler_is_first_order_and_rk4_fourth_order():
    """Halving the step halves Euler's error and divides RK4's by about 16."""
    coarse = load(diagram("msd.yaml"), set={"solver.log_step": 0.1})

    def error(method, step):
        res = coarse.simulate(t_end=2.0, method=method, step=step)
        np.testing.assert_array_equal(res.time, np.arange(21) / 10)
        return np.max(np.abs(res["pos.out"][:, 0] - msd_exact(res.time)[0]))

    assert 1.8 < error("euler", "1 ms") / error("euler", "0.5 ms") < 2.2
    assert 13 < error("casadi-rk4", "0.1") / error("casadi-rk4", "0.05") < 19


@pytest.mark.parametrize("method", ["casadi-rk4", "batch"])
def test_casadi_rk4_runs_each_step_with_its_own_length(method):
    """Runs of one system at 0.5 ms then 1 ms steps (one step per tick both times): the
    second is the 1 ms RK4 solution, close to the closed form, not a rerun of the first."""
    from hrisim.studies.batch import run_batch

    d = load(diagram("msd.yaml"))

    def final(step):
        if method == "casadi-rk4":
            return d.simulate(t_end=1.0, method="casadi-rk4", step=step)["pos.out"][-1, 0]
        run, _, _ = d.prepare(1.0, "casadi-rk4", step, ["pos.out"], False, None)
        trace = run_batch([run])[0]
        return np.atleast_1d(trace.y[-1, trace.columns[("pos", "out")]])[0]

    final("0.5 ms")
    assert final("1 ms") == pytest.approx(msd_exact(1.0)[0], abs=1e-6)


def test_auto_picks_an_accurate_variable_step_mode(msd):
    res = msd.simulate()
    assert res.method == "cvodes"
    assert np.max(np.abs(res["pos.out"][:, 0] - msd_exact(res.time)[0])) < 1e-6


@pytest.fixture(scope="module")
def lag():
    return load(diagram("lag.yaml"))


def _check_lag(res, t_step=T_STEP, tol=1e-6):
    t = res.time
    expected = lag_exact(t, t_step)
    for name in ("tf.out", "y.out"):
        assert np.max(np.abs(res[name][:, 0] - expected)) < tol, name
    # right after the step: the first log instant past t_step
    after = int(np.searchsorted(t, t_step, side="right"))
    assert 0 < t[after] - t_step <= 1e-3 + 1e-12
    for name in ("tf.out", "y.out"):
        value = res[name][after, 0]
        assert value == pytest.approx(1 - np.exp(-(t[after] - t_step) / T_LAG), abs=tol), name
        assert res[name][after - 1, 0] == pytest.approx(0.0, abs=tol)
    np.testing.assert_array_equal(res["u.y"][:, 0], (t >= t_step).astype(float))


@pytest.mark.parametrize("method", ["scipy", "cvodes"])
def test_first_order_lag_step_response(lag, method):
    _check_lag(lag.simulate(method=method))


@pytest.mark.parametrize("method", ["rk4", "casadi-rk4"])
def test_first_order_lag_step_response_fixed_step(lag, method):
    """The fixed step that ends at t_step must not see the step in its last stage."""
    _check_lag(lag.simulate(method=method, step="0.1 ms"))


def test_step_on_a_log_instant_is_right_continuous(lag):
    """At t_step itself the Step reads 'after' while the lag has not moved yet."""
    d = load(diagram("lag.yaml"), set={"u.t_step": "500 ms"})
    res = d.simulate(method="scipy")
    i = int(np.flatnonzero(np.isclose(res.time, 0.5))[0])
    assert res["u.y"][i, 0] == 1.0 and res["u.y"][i - 1, 0] == 0.0
    # zero up to the integrator's own tolerance (atol 1e-12): nothing of the step leaks back
    assert res["y.out"][i, 0] == pytest.approx(0.0, abs=1e-9)
    assert res["y.out"][i + 1, 0] == pytest.approx(1 - np.exp(-0.001 / T_LAG), abs=1e-9)
    _check_lag(res, t_step=0.5)


@pytest.mark.parametrize("method", ["scipy", "rk4"])
def test_the_final_instant_is_logged(lag, method):
    res = lag.simulate(t_end=0.5005, method=method)
    assert res.time[-1] == 0.5005
    assert res["y.out"][-1, 0] == pytest.approx(lag_exact(np.array(0.5005)), abs=1e-6)


@pytest.mark.parametrize("method", ["rk4", "casadi-rk4"])
def test_a_step_off_the_step_grid_splits_that_step_only(write, method):
    path = write("off_grid.yaml", """
        solver: {t_end: 1, log_step: 1 ms, step: 1 ms}
        blocks:
          s: {type: Step, t_step: 0.3217}
          i: {type: Integrator}
          hold: {type: ZeroOrderHold, period: 10 ms}
        connections: [s.y -> i.in, i.out -> hold.in]
        log: [i.out, hold.out]
        """)
    res = load(path).simulate(method=method)
    assert res.time.size == 1001  # the 1 ms grid is kept, not refined to 0.1 ms
    exact = np.clip(res.time - 0.3217, 0, None)
    assert np.max(np.abs(res["i.out"][:, 0] - exact)) < 1e-12
    held = np.clip(np.floor(res.time / 0.01 + 1e-9) * 0.01 - 0.3217, 0, None)
    assert np.max(np.abs(res["hold.out"][:, 0] - held)) < 1e-12


FAST_WN, FAST_ZETA = 200.0, 0.01  # spring.k = -4e4, damper.k = -4


def _rk4_propagation(h: float, n: int) -> np.ndarray:
    """(x, v / wn) after n RK4 steps of exactly h on x'' + 2 zeta wn x' + wn² x = 0 from
    x = 1, v = 0: R(A h)^n x0 with R(s) = 1 + s + s²/2 + s³/6 + s⁴/24, from the matrix."""
    a = np.array([[0.0, 1.0], [-FAST_WN**2, -2 * FAST_ZETA * FAST_WN]]) * h
    r = np.eye(2) + a + a @ a / 2 + a @ a @ a / 6 + a @ a @ a @ a / 24
    x, v = np.linalg.matrix_power(r, n) @ np.array([1.0, 0.0])
    return np.array([x, v / FAST_WN])


@pytest.mark.parametrize("method", ["rk4", "casadi-rk4"])
@pytest.mark.parametrize("step, taken, common", [(0.3e-3, 0.25e-3, 0.1e-3),
                                                 (2.78e-4, 0.25e-3, 2e-6),
                                                 (1e-3, 1e-3, None), (2.5e-3, 1e-3, 0.5e-3)])
def test_a_fixed_step_is_the_longest_that_fits_the_log_grid_and_is_at_most_the_step(
        method, step, taken, common):
    """Under a 1 ms log a step of 0.3 ms runs four steps of 0.25 ms per log instant, not
    the 0.1 ms that divides both (2.78e-4 s: 0.25 ms, not 2 us), and a step longer than
    the log's runs at 1 ms. The state after 0.5 s is 0.5 / ``taken`` RK4 steps of ``taken``
    to rounding, and differs from the run at the ``common`` divisor by the RK4 error."""
    d = load(diagram("msd.yaml"), set={"spring.k": -FAST_WN**2, "damper.k": -4.0})
    res = d.simulate(method=method, step=step, t_end=0.5)
    final = np.array([res["pos.out"][-1, 0], res["vel.out"][-1, 0] / FAST_WN])
    np.testing.assert_allclose(final, _rk4_propagation(taken, round(0.5 / taken)),
                               rtol=0, atol=1e-10)
    if common is not None:
        assert np.max(np.abs(final - _rk4_propagation(common, round(0.5 / common)))) > 1e-7


def test_a_saturation_open_on_one_side_runs_and_clips_on_the_other(write):
    """lower: -.inf is no lower limit (its parameter allows +-inf, and the run keeps it):
    out = min(t, 0.5) on a unit ramp."""
    path = write("clip.yaml", """
        solver: {t_end: 1, log_step: 10 ms, method: rk4, step: 10 ms}
        blocks:
          one: {type: Step, t_step: 0}
          ramp: {type: Integrator}
          clip: {type: Saturation, lower: -.inf, upper: 0.5}
        connections: [one.y -> ramp.in, ramp.out -> clip.in]
        log: [clip.out]
        """)
    res = load(path).simulate()
    np.testing.assert_allclose(res["clip.out"][:, 0], np.minimum(res.time, 0.5), atol=1e-12)
