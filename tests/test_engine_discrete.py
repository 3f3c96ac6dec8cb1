"""Discrete and multi-rate blocks on the integer tick grid, and the grid itself.

The expected values are computed here from the block equations with plain numpy: a sample
and hold reads its input at t_k = k * period, a unit delay gives in(t_k-1), a rate limiter
moves by at most rate * period per sample.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import diagram

from hrisim.core.clock import Clock
from hrisim.core.diagram import load

ALL_METHODS = ["scipy", "cvodes", "rk4", "casadi-rk4", "euler"]


def sine(t):
    """The source of tests/diagrams/multirate.yaml."""
    return 2.0 * np.sin(2 * np.pi * 3.0 * t + 0.1)


def last_sample(t, period):
    """Index k of the last sample instant k * period at or before t (t on a finer grid)."""
    return np.floor(np.asarray(t) / period + 1e-9).astype(int)


@pytest.fixture(scope="module")
def multirate():
    return load(diagram("multirate.yaml"))


@pytest.fixture(scope="module", params=ALL_METHODS)
def multirate_run(request, multirate):
    return multirate.simulate(method=request.param)


def test_log_instants_are_exact_ticks(multirate_run):
    # log every 0.25 ms to 1 s: instant k is k / 4000 s, computed without accumulation
    np.testing.assert_array_equal(multirate_run.time, np.arange(4001) / 4000)


def test_hold_at_1khz_reads_the_input_at_each_sample_instant(multirate_run):
    res = multirate_run
    k = last_sample(res.time, 1e-3)
    np.testing.assert_allclose(res["zoh_fast.out"][:, 0], sine(k / 1000), rtol=0, atol=1e-12)
    # and on the sample instants themselves the held value is the input there
    on = np.isclose(res.time * 1000, np.round(res.time * 1000), rtol=0, atol=1e-9)
    np.testing.assert_allclose(res["zoh_fast.out"][on, 0], res["src.y"][on, 0], atol=1e-12)


def test_hold_at_100hz_next_to_1khz(multirate_run):
    res = multirate_run
    k = last_sample(res.time, 1e-2)
    np.testing.assert_allclose(res["zoh_slow.out"][:, 0], sine(k / 100), rtol=0, atol=1e-12)
    # both holds agree on the common instants and the slow one is constant between its own
    common = np.isclose(res.time * 100, np.round(res.time * 100), rtol=0, atol=1e-9)
    np.testing.assert_allclose(res["zoh_slow.out"][common], res["zoh_fast.out"][common],
                               atol=1e-12)
    window = (res.time >= 0.02) & (res.time < 0.03)
    assert np.ptp(res["zoh_slow.out"][window, 0]) == 0.0


def test_unit_delay_gives_the_previous_sample(multirate_run):
    res = multirate_run
    k = last_sample(res.time, 1e-3)
    expected = np.where(k >= 1, sine((k - 1) / 1000), -5.0)
    np.testing.assert_allclose(res["delay.out"][:, 0], expected, rtol=0, atol=1e-12)


def test_rate_limiter_limits_the_slope(multirate_run):
    res = multirate_run
    rate, period = 4.0, 1e-3
    out, reference = 0.0, []
    for k in range(1001):  # out_k = out_k-1 + clip(in_k - out_k-1, -rate T, rate T)
        out += float(np.clip(sine(k * period) - out, -rate * period, rate * period))
        reference.append(out)
    k = last_sample(res.time, period)
    np.testing.assert_allclose(res["limit.out"][:, 0], np.array(reference)[k], atol=1e-12)
    per_sample = np.diff(res["limit.out"][::4, 0])
    assert np.max(np.abs(per_sample)) <= rate * period * (1 + 1e-9)
    # the sine is faster than the limit (2 * 2 pi * 3 = 37.7 /s > 4 /s): it is active
    assert np.max(np.abs(per_sample)) == pytest.approx(rate * period, rel=1e-9)


def test_integral_of_the_held_signal(multirate_run):
    """A continuous state driven by the hold: exact sum of the held values times h."""
    res = multirate_run
    k = last_sample(res.time, 1e-3)
    held = sine(np.arange(1001) / 1000)
    before = np.concatenate([[0.0], np.cumsum(held * 1e-3)])
    expected = before[k] + held[k] * (res.time - k / 1000)
    np.testing.assert_allclose(res["area.out"][:, 0], expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("method", ALL_METHODS)
def test_sampled_feedback_loop(method):
    """x' = -K zoh(x): x(t_k) = (1 - K h)^k exactly, linear in between."""
    res = load(diagram("sampled_loop.yaml")).simulate(method=method)
    t = res.time
    np.testing.assert_array_equal(t, np.arange(401) / 2000)
    k = last_sample(t, 1e-3)
    x_k = (1 - 50.0 * 1e-3) ** k
    np.testing.assert_allclose(res["sampler.out"][:, 0], x_k, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res["plant.out"][:, 0], x_k * (1 - 50.0 * (t - k / 1000)),
                               rtol=0, atol=1e-9)
    j = last_sample(t, 1e-2)
    np.testing.assert_allclose(res["watch.out"][:, 0], (1 - 0.05) ** (10 * j), atol=1e-9)
    np.testing.assert_allclose(res["delay.out"][:, 0],
                               np.where(k >= 1, (1 - 0.05) ** (k - 1), 3.0), atol=1e-9)


@pytest.mark.parametrize("method", ["scipy", "cvodes", "rk4", "casadi-rk4", "euler", "auto"])
def test_hold_of_a_ramp(method):
    res = load(diagram("zoh_ramp.yaml")).simulate(method=method)
    t = res.time
    np.testing.assert_array_equal(t, np.arange(5001) / 10000)
    k = last_sample(t, 1e-3)
    np.testing.assert_allclose(res["hold.out"][:, 0], 0.5 + 3.0 * k / 1000, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["ramp.y"][:, 0], 0.5 + 3.0 * t, rtol=0, atol=1e-12)


def test_static_diagram_with_auto(write):
    path = write("static.yaml", """
        blocks:
          s: {type: Sine, amplitude: 2.0, frequency: 5 Hz}
          g: {type: Gain, k: -3.0}
        connections:
          - s.y -> g.in
        log: [g.out]
        solver: {t_end: 0.2, log_step: 1 ms}
        """)
    res = load(path).simulate()
    np.testing.assert_allclose(res["g.out"][:, 0], -6.0 * np.sin(2 * np.pi * 5 * res.time),
                               atol=1e-12)


def test_hold_with_offset(write):
    path = write("offset.yaml", """
        blocks:
          ramp: {type: Ramp, slope: 1.0}
          hold: {type: ZeroOrderHold, period: 2 ms, offset: 0.5 ms, initial: -1.0}
        connections:
          - ramp.y -> hold.in
        log: [hold.out]
        solver: {t_end: 0.02, log_step: 0.25 ms}
        """)
    res = load(path).simulate(method="rk4")
    t = res.time
    k = np.floor((t - 0.5e-3) / 2e-3 + 1e-9)
    expected = np.where(t >= 0.5e-3 - 1e-12, 0.5e-3 + 2e-3 * k, -1.0)
    np.testing.assert_allclose(res["hold.out"][:, 0], expected, rtol=0, atol=1e-12)


# -- the tick grid ----------------------------------------------------------------------------
K0 = 10**7  # 10^4 s at 1 kHz
WINDOW = np.arange(K0, K0 + 10**4)


@pytest.fixture(scope="module")
def clock():
    return Clock([1e-3, 10e-3, 10.0, 1e4])


def test_clock_base_is_the_common_divisor():
    assert float(Clock([1e-3, 10e-3]).base) == 1e-3
    assert float(Clock([1e-3, 0.25e-3, 10e-3]).base) == 0.25e-3
    assert float(Clock([2e-3, 3e-3]).base) == 1e-3
    assert float(Clock([0.3217, 1e-3]).base) == 1e-4


def test_clock_time_near_ten_million_ticks(clock):
    """time(k) is k / 1000 exactly (no accumulated drift) over 10^4 ticks past 10^7."""
    times = np.array([clock.time(int(k)) for k in WINDOW])
    np.testing.assert_array_equal(times, WINDOW / 1000)
    np.testing.assert_array_equal(clock.time(WINDOW), WINDOW / 1000)
    assert clock.time(K0) == 1e4


def test_clock_hits_near_ten_million_ticks(clock):
    end = int(WINDOW[-1])
    fast = clock.hits(1e-3, 9999.0, end)       # 1 kHz from 9999 s on
    np.testing.assert_array_equal(fast, np.arange(9_999_000, end + 1))
    slow = clock.hits(10e-3, 9999.0, end)      # 100 Hz from 9999 s on
    np.testing.assert_array_equal(slow, np.arange(9_999_000, end + 1, 10))
    inside = slow[slow >= K0]
    assert np.all(inside % 10 == 0) and np.array_equal(np.intersect1d(fast, slow), slow)
    np.testing.assert_array_equal(clock.time(inside), inside / 1000)


def test_clock_ticks_round_trip_near_ten_million_ticks(clock):
    bad = [int(k) for k in WINDOW if _ticks_or_none(clock, clock.time(int(k))) != k]
    assert bad == []


def _ticks_or_none(clock, seconds):
    try:
        return clock.ticks(seconds)
    except ValueError:
        return None


def test_clock_ticks_round_trip_near_zero(clock):
    for k in range(0, 20000):
        assert clock.ticks(clock.time(k)) == k


@pytest.mark.parametrize("method", ALL_METHODS)
def test_holds_in_series_update_from_the_values_just_before_the_instant(method):
    """first(t_k) = ramp(t_k); second(t_k) = first(t_k^-); slow(t_10j) = second(t_10j^-)."""
    res = load(diagram("hold_chain.yaml")).simulate(method=method)
    t = res.time
    np.testing.assert_array_equal(t, np.arange(201) / 2000)
    k = last_sample(t, 1e-3)

    def first_before(k):  # held from the previous instant, the initial value before t_0
        return np.where(k >= 1, (k - 1) / 1000, -1.0)

    def second_before(k):
        return np.where(k >= 1, first_before(k - 1), -2.0)

    np.testing.assert_allclose(res["first.out"][:, 0], k / 1000, rtol=0, atol=1e-15)
    np.testing.assert_allclose(res["second.out"][:, 0], first_before(k), rtol=0, atol=1e-15)
    j = last_sample(t, 1e-2)
    slow = second_before(10 * j)
    np.testing.assert_allclose(res["slow.out"][:, 0], slow, rtol=0, atol=1e-15)
    levels = second_before(10 * np.arange(11))
    before = np.concatenate([[0.0], np.cumsum(levels * 1e-2)])
    np.testing.assert_allclose(res["area.out"][:, 0], before[j] + slow * (t - j / 100),
                               rtol=0, atol=1e-12)
