"""Calling a CasADi function from Python with numpy arrays, without DM conversions.

CasADi's buffer interface evaluates in well under a microsecond, against tens of
microseconds for ``f(x).full()``; the fixed-step loops and the opaque-block inputs use it.
For large arrays (a run's log, a chunk of ticks) it also skips the conversion to and from
``DM``, which costs more than a compiled function's evaluation: :class:`DenseCall`.

A buffer holds the function's working memory, so each thread has its own: a system's
cached functions can serve runs in several threads at once.
"""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np


class _FixedBuffers(threading.local):
    """One thread's buffer of ``f`` bound to arrays of its inputs' and outputs' sizes."""

    def __init__(self, f: ca.Function):
        self.buffer, self.run = f.buffer()
        self.args = [np.zeros(f.size1_in(i) * f.size2_in(i)) for i in range(f.n_in())]
        self.outs = [np.zeros(f.size1_out(i) * f.size2_out(i)) for i in range(f.n_out())]
        for i, array in enumerate(self.args):
            self.buffer.set_arg(i, memoryview(array))
        for i, array in enumerate(self.outs):
            self.buffer.set_res(i, memoryview(array))


class FastFunction:
    """``f(*arrays) -> array`` (or a tuple for several outputs) through ``Function.buffer``.

    Inputs and outputs are dense and flattened column-major; results are fresh copies.
    """

    def __init__(self, f: ca.Function):
        self.f = dense(f)
        self._local = _FixedBuffers(self.f)

    def __call__(self, *args):
        local = self._local
        for target, value in zip(local.args, args, strict=True):
            if type(value) is np.ndarray and value.ndim == 1:
                target[:] = value
            elif isinstance(value, float | int):
                target[0] = value
            else:
                target[:] = np.asarray(value, dtype=float).reshape(-1, order="F")
        local.run()
        if len(local.outs) == 1:
            return local.outs[0].copy()
        return tuple(out.copy() for out in local.outs)


class _Buffer(threading.local):
    """One thread's buffer of ``f``, bound to the caller's arrays at each call."""

    def __init__(self, f: ca.Function):
        self.buffer, self.run = f.buffer()


class DenseCall:
    """``f(*arrays) -> [array, ...]`` for large arrays: the inputs are read and the outputs
    written in place (one array per output, shaped as the output), through one buffer per
    thread made once (making one costs more than a short compiled evaluation)."""

    def __init__(self, f: ca.Function):
        self.f = dense(f)
        self._in = [(self.f.size1_in(i), self.f.size2_in(i)) for i in range(self.f.n_in())]
        self._out = [(self.f.size1_out(i), self.f.size2_out(i)) for i in range(self.f.n_out())]
        self._local = _Buffer(self.f)

    def __call__(self, *args) -> list[np.ndarray]:
        buffer, keep = self._local.buffer, []
        for i, (value, shape) in enumerate(zip(args, self._in, strict=True)):
            value = np.asarray(value, dtype=float)
            if value.ndim == 1:  # a column, repeated across the columns where it is short
                value = value.reshape(shape if value.size == shape[0] * shape[1] else (-1, 1),
                                      order="F")
            array = np.asfortranarray(np.broadcast_to(value, shape))
            keep.append(array)  # alive until the call returns
            buffer.set_arg(i, memoryview(array.reshape(-1, order="F")))
        outs = [np.empty(shape, order="F") for shape in self._out]
        for i, array in enumerate(outs):
            buffer.set_res(i, memoryview(array.reshape(-1, order="F")))
        self._local.run()
        return outs


def dense(f: ca.Function) -> ca.Function:
    """``f`` with every output dense (what the buffer interface fills), the same numbers."""
    kind = ca.SX if f.is_a("SXFunction") else ca.MX  # e.g. an integrator needs MX
    symbols = [kind.sym(f.name_in(i), f.size1_in(i), f.size2_in(i)) for i in range(f.n_in())]
    outputs = f.call(symbols)
    return ca.Function(f.name(), symbols, [ca.densify(o) for o in outputs])
