"""An FMI 2.0 binary: unzipped, loaded, instantiated, and called through ctypes.

`Fmi2Instance` owns the library, the instance and the exchange arrays (allocated once), and
turns a failed call into an `FmuCallError` that quotes the FMU's log.  The block talks to it
through a small interface (``u``, ``y``, ``y_after_step``, ``x``, ``dx`` and the methods
below) that does not depend on the FMI version.
"""

from __future__ import annotations

import collections
import ctypes
import shutil
import weakref

import numpy as np

from hrisim.core.block import ParamError

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_FMI_WARNING = 1
_LOG_LINES = 20
_NEW_DISCRETE_STATES_LIMIT = 1000


def _status_text(status) -> str:
    if status is None:
        return "no instance"
    label = _STATUS[status] if 0 <= status < len(_STATUS) else "illegal status"
    return f"status {status} ({label})"


class FmuCallError(ParamError):
    """An FMI function returned discard, error or fatal (or could not instantiate).

    The message names the block, the function and the status and quotes the FMU's last log
    lines; ``function`` and ``status`` hold the first two.
    """

    def __init__(self, param: str, block: str, function: str, status, log: list[str],
                 fix: str = ""):
        lines = "".join(f"\n    {line}" for line in log) or " (the FMU logged nothing)"
        super().__init__(param, f"FMU block '{block}': {function} failed with "
                         f"{_status_text(status)}; FMU log:{lines}", fix)
        self.function = function
        self.status = status


def _cleanup(holder: dict, unzip_dir: str) -> None:
    """Free the instance and the library of a block that is gone, and its unzipped files."""
    fmu = holder.get("fmu")
    if fmu is not None:
        if fmu.component is not None:
            fmu._functions["fmi2FreeInstance"](fmu.component)
            fmu.component = None
        try:
            fmu.freeLibrary()
        except Exception:  # the process may already be tearing the library down
            pass
    shutil.rmtree(unzip_dir, ignore_errors=True)


def _array(ctype, values):
    return (ctype * max(len(values), 1))(*values)


class Fmi2Instance:
    """The binary of one FMU block.

    Parameters
    ----------
    fmu_path : pathlib.Path
        The ``.fmu`` file.
    md : fmpy.model_description.ModelDescription
        Its model description.
    interface : {"cs", "me"}
        Co-Simulation or Model Exchange.
    block : str
        The block's name (instance name, and cited in errors).
    inputs, outputs : list
        The variables exchanged as inputs and outputs, in the order of ``u`` and ``y``.
    n_states : int
        Number of continuous states (Model Exchange).
    param_names : dict
        The block parameters errors cite, by role (``path``, ``start_values``, ...).
    """

    def __init__(self, fmu_path, md, interface, block, inputs, outputs, n_states,
                 param_names):
        self.fmu_path, self.md, self.interface, self.block = fmu_path, md, interface, block
        self.param_names = param_names
        self.model_identifier = (md.coSimulation if interface == "cs"
                                 else md.modelExchange).modelIdentifier
        self._u_vr = _array(ctypes.c_uint, [v.valueReference for v in inputs])
        self._y_vr = _array(ctypes.c_uint, [v.valueReference for v in outputs])
        self.nu, self.ny, self.nx = len(inputs), len(outputs), n_states
        self.u = np.zeros(max(self.nu, 1))
        self.y = np.zeros(max(self.ny, 1))
        self.y_after_step = np.zeros(max(self.ny, 1))
        self.x = np.zeros(max(self.nx, 1))
        self.dx = np.zeros(max(self.nx, 1))
        double_p = ctypes.POINTER(ctypes.c_double)
        self._u_ptr, self._y_ptr, self._y_after_ptr, self._x_ptr, self._dx_ptr = (
            a.ctypes.data_as(double_p) for a in (self.u, self.y, self.y_after_step, self.x,
                                                 self.dx))
        self._holder: dict = {}
        self._log: collections.deque[str] = collections.deque(maxlen=_LOG_LINES)
        self._c = None

    # -- loading -------------------------------------------------------------------------------
    def load(self) -> None:
        """Unzip the FMU and load its library (once)."""
        if self._holder.get("fmu") is not None:
            return
        import fmpy
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        from .binary import load_binary
        from .inspect import FmuError

        try:
            fmu, unzip_dir = load_binary(self.fmu_path, self.md, self.interface, self.block)
        except FmuError as exc:
            raise ParamError(self.param_names["path"], f"FMU block '{self.block}': {exc}",
                             "rebuild the FMU for this platform") from exc
        weakref.finalize(self, _cleanup, self._holder, unzip_dir)
        self._holder["fmu"] = fmu
        log = self._log

        def logger(env, instance, status, category, message):
            text = message.decode(errors="replace") if message else ""
            cat = category.decode(errors="replace") if category else ""
            log.append(f"[{_STATUS[status] if 0 <= status < 6 else status}] {cat}: {text}")

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        try:  # formats printf-style messages in C before they reach the Python logger
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(callbacks))
        except Exception:
            pass
        self._callbacks = callbacks
        self._fn = fmu._functions

    # -- calls ---------------------------------------------------------------------------------
    def fail(self, function: str, status, param: str = "path"):
        """Raise the `FmuCallError` of a failed call, citing the block parameter ``param``."""
        fix = {"start_values": "check the start values against 'hrisim fmu check FILE'"}.get(
            param, "see the FMU's log above")
        raise FmuCallError(self.param_names.get(param, param), self.block, function, status,
                           list(self._log), fix)

    def _call(self, function: str, *args, param: str = "path", label: str | None = None):
        status = self._fn[function](self._c, *args)
        if status > _FMI_WARNING:
            self.fail(label or function, status, param)

    def instantiate(self, t0: float, starts) -> None:
        """A fresh instance, set up at ``t0`` with the start values, initialised.

        ``starts`` is ``[(value reference, type, value)]``.  Co-Simulation: the outputs
        after initialisation are read into ``y``.
        """
        self.load()
        fmu = self._holder["fmu"]
        if fmu.component is not None:  # a run that was not stopped
            self.free()
        self._log.clear()
        try:
            fmu.instantiate(callbacks=self._callbacks)
        except Exception:
            fmu.component = None
            self.fail("fmi2Instantiate", None)
        self._c = fmu.component
        self._call("fmi2SetupExperiment", 0, 0.0, float(t0), 0, 0.0)
        for vr, kind, value in starts:
            ref = (ctypes.c_uint * 1)(vr)
            if kind == "Real":
                self._call("fmi2SetReal", ref, 1, (ctypes.c_double * 1)(value),
                           param="start_values")
            elif kind == "Boolean":
                self._call("fmi2SetBoolean", ref, 1, (ctypes.c_int * 1)(int(value)),
                           param="start_values")
            else:
                self._call("fmi2SetInteger", ref, 1, (ctypes.c_int * 1)(int(value)),
                           param="start_values")
        self._call("fmi2EnterInitializationMode", param="start_values")
        self._call("fmi2ExitInitializationMode", param="start_values")
        if self.interface == "cs":
            self.read_outputs()

    def set_inputs(self) -> None:
        """Pass ``u`` to the FMU."""
        if self.nu:
            self._call("fmi2SetReal", self._u_vr, self.nu, self._u_ptr,
                       label="fmi2SetReal (inputs)")

    def read_outputs(self) -> None:
        """Read the FMU's outputs into ``y``."""
        self._call("fmi2GetReal", self._y_vr, self.ny, self._y_ptr,
                   label="fmi2GetReal (outputs)")

    def do_step(self, t: float, h: float) -> None:
        """Co-Simulation: advance from ``t`` by ``h``; outputs into ``y_after_step``."""
        self._call("fmi2DoStep", t, h, 1, label=f"fmi2DoStep(t = {t:.9g} s, h = {h:g} s)")
        self._call("fmi2GetReal", self._y_vr, self.ny, self._y_after_ptr,
                   label="fmi2GetReal (outputs)")

    # -- Model Exchange ------------------------------------------------------------------------
    def settle_discrete_states(self):
        """The event iteration: fmi2NewDiscreteStates until no new discrete states are needed.

        Returns the last ``fmi2EventInfo``.
        """
        from fmpy.fmi2 import fmi2EventInfo

        info = fmi2EventInfo()
        for _ in range(_NEW_DISCRETE_STATES_LIMIT):
            self._call("fmi2NewDiscreteStates", ctypes.byref(info))
            if info.terminateSimulation:
                self.fail("fmi2NewDiscreteStates (the FMU asked to terminate)", 0)
            if not info.newDiscreteStatesNeeded:
                break
        return info

    def enter_continuous_time_mode(self) -> None:
        self._call("fmi2EnterContinuousTimeMode")

    def read_states(self) -> None:
        """Read the continuous states into ``x``."""
        if self.nx:
            self._call("fmi2GetContinuousStates", self._x_ptr, self.nx)

    def set_time_and_states(self, t: float, x) -> None:
        """Set the time and the continuous states ``x``."""
        self._call("fmi2SetTime", t)
        if self.nx:
            self.x[:self.nx] = x
            self._call("fmi2SetContinuousStates", self._x_ptr, self.nx)

    def read_derivatives(self) -> np.ndarray:
        """The state derivatives at the time, state and inputs set last (a view of ``dx``)."""
        self._call("fmi2GetDerivatives", self._dx_ptr, self.nx)
        return self.dx[:self.nx]

    def free(self) -> None:
        """Terminate and free the instance, if there is one."""
        fmu = self._holder.get("fmu")
        if fmu is None or fmu.component is None:
            return
        self._fn["fmi2Terminate"](fmu.component)  # may fail after an error; freed anyway
        self._fn["fmi2FreeInstance"](fmu.component)
        fmu.component = None
        self._c = None
