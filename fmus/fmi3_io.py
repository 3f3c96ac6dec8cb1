"""An FMI 3.0 binary, called through fmpy's FMI 3 ctypes bindings (see `hrisim.fmus.fmi_io`).

Co-Simulation runs without event mode and without early return; Model Exchange as in FMI 2
(fmi3UpdateDiscreteStates is the event iteration).  The resources folder is passed as a path
(``resourcePath``), as FMI 3.0 asks.
"""

from __future__ import annotations

import ctypes

from .exchange import FMI3_TYPES
from .fmi_io import FmiInstance


class Fmi3Instance(FmiInstance):
    """An FMI 3.0 Co-Simulation or Model Exchange instance (fmi3* functions)."""

    TYPES = FMI3_TYPES
    PREFIX = "fmi3"
    DERIVATIVES = "GetContinuousStateDerivatives"
    DISCRETE_UPDATE = "fmi3UpdateDiscreteStates"

    def _instantiate(self, fmu) -> None:
        def logger(env, status, category, message):
            self._log_message(status, category, message)

        fmu.instantiate(logMessage=logger)

    def _enter_initialization(self, t0: float) -> None:
        self.call("EnterInitializationMode", 0, 0.0, float(t0), 0, 0.0,
                  param="start_values")

    def _values_call(self, function: str, group) -> tuple:
        return group.refs, group.n_refs, group.pointer, group.n_values

    def _string_count(self) -> tuple:
        return (1,)

    def _read_binary(self, ref) -> bytes:
        size = (ctypes.c_size_t * 1)()
        value = (ctypes.POINTER(ctypes.c_uint8) * 1)()
        self.call("GetBinary", ref, 1, size, value, 1)
        return ctypes.string_at(value[0], size[0]) if size[0] else b""

    def _discrete_update(self):
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        more, terminate, nominals, changed, defined = (fmi3Boolean() for _ in range(5))
        next_time = fmi3Float64()
        self.call("UpdateDiscreteStates", *(ctypes.byref(a) for a in (
            more, terminate, nominals, changed, defined, next_time)))
        return (more.value, terminate.value, changed.value,
                next_time.value if defined.value else None)

    def do_step(self, t: float, h: float) -> float | None:
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64

        event, terminate, early = fmi3Boolean(), fmi3Boolean(), fmi3Boolean()
        last = fmi3Float64()
        self.call("DoStep", t, h, True, ctypes.byref(event), ctypes.byref(terminate),
                  ctypes.byref(early), ctypes.byref(last),
                  label=f"fmi3DoStep(t = {t:.9g} s, h = {h:g} s)")
        self.read_outputs(self.y_after_step)
        return last.value if terminate.value else None

    def completed_integrator_step(self) -> tuple[bool, bool]:
        from fmpy.fmi3 import fmi3Boolean

        enter_event_mode, terminate = fmi3Boolean(), fmi3Boolean()
        self.call("CompletedIntegratorStep", True, ctypes.byref(enter_event_mode),
                  ctypes.byref(terminate))
        return bool(enter_event_mode.value), bool(terminate.value)
