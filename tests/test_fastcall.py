"""The buffer calls of CasADi functions: the numbers of ``f(x).full()``, and a function cached
on a system may serve several threads at once (each has its own buffer)."""

from __future__ import annotations

import sys
import threading

import casadi as ca
import numpy as np
import pytest

from hrisim.core.fastcall import DenseCall, FastFunction

x = ca.SX.sym("x", 3)
p = ca.SX.sym("p", 2)
F = ca.Function("f", [x, p], [ca.vertcat(ca.sin(x) * p[0], p[1]), ca.sumsqr(x)])


def test_a_fast_call_gives_the_numbers_of_a_full_call():
    args = (np.array([0.1, -2.0, 3.0]), np.array([2.0, 5.0]))
    y, s = FastFunction(F)(*args)
    assert np.array_equal(y, F(*args)[0].full().ravel())
    assert np.array_equal(s, F(*args)[1].full().ravel())


def test_a_dense_call_of_a_mapped_function_repeats_a_short_column():
    mapped = DenseCall(F.map(4))
    xs = np.arange(12.0).reshape(3, 4)
    p0 = np.array([2.0, 5.0])  # one column for every point, as CasADi repeats it
    y, s = mapped(xs, p0)
    assert y.shape == (4, 4) and s.shape == (1, 4)
    assert np.array_equal(y, F.map(4)(xs, p0)[0].full())
    assert np.array_equal(s, F.map(4)(xs, p0)[1].full())


@pytest.mark.parametrize("kind", [FastFunction, DenseCall])
def test_one_function_called_from_several_threads_gives_each_its_own_numbers(kind):
    f, errors = kind(F), []

    def work(k):
        xk, pk = np.array([k, 2.0 * k, -k]) / 7.0, np.array([k + 1.0, -k])
        expected = F(xk, pk)[0].full().ravel()
        for _ in range(3000):
            y = f(xk, pk)[0]
            if not np.array_equal(np.ravel(y), expected):
                errors.append(k)
                return

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter can
    try:
        threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert errors == []
