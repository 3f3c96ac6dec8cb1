"""An FMI 2.0 FMU as a diagram block: Co-Simulation stepped at a communication period, or
Model Exchange with the FMU's continuous states integrated by the engine.

Ports come from the model description (see `hrisim.fmus.ports`); the binary is driven by
`hrisim.fmus.fmi2_io.Fmi2Instance`, which calls the ``fmi2*`` functions directly through
ctypes with arrays allocated once per block, so a communication step costs a few
microseconds.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from hrisim.core.block import OpaqueBlock, Param, ParamError, Port, Sampling
from hrisim.core.registry import register

from .fmi2_io import Fmi2Instance, FmuCallError
from .ports import group_ports, output_feedthrough, resolve_starts, start_number

__all__ = ["Fmu", "FmuCallError", "group_ports"]


@register
class Fmu(OpaqueBlock):
    """An FMI 2.0 FMU (Co-Simulation or Model Exchange).

    Inputs: the FMU's Real input variables, grouped into vectors by name (``tau[1..3]`` or
    ``tau1..tau3`` -> ``tau``, size 3).  Outputs: its Real output variables, grouped the same
    way.  ``hrisim fmu check FILE`` lists them.

    Co-Simulation (``interface: cs``) communicates every step h (``step``) at t_k = k h.
    When, and in which order, the FMUs of a diagram read outputs, set inputs and step is
    decided by the co-simulation master (`hrisim.fmus.master`, Jacobi by default): at each
    point the outputs y(t_k) are read, the inputs u(t_k) set from their drivers, then
    fmi2DoStep(t_k, h) advances the FMU to t_k + h with u held.  The outputs hold between
    points.  The feedthrough is the one the model description declares: an output that
    depends directly on an input is read again once that input is set at the point.

    Model Exchange (``interface: me``): the FMU's continuous states are states of the
    diagram integrated by the engine's solver, outputs are evaluated at the solver's time
    and state, and the feedthrough is the one the model description declares.  No
    sampling; FMUs with event indicators or time events are not supported.  This needs
    an engine that calls :meth:`set_state_numeric` and :meth:`derivative_numeric`.

    ``start_values`` sets start values before initialisation, by variable name or by
    vector name (``{q: [0.1, 0.2, 0.3], m1: 4.5, 'tau[2]': 0}``, values may carry units).
    """

    type_name = "Fmu"
    summary = "an FMI 2.0 FMU: co-simulation stepped every 'step', or model exchange"
    params = {
        "path": Param(doc="the .fmu file (relative to the diagram's folder)", kind="text"),
        "start_values": Param({}, "start values by FMU variable or vector name", kind="any"),
        "interface": Param(None, "cs (co-simulation) or me (model exchange); default: cs if "
                           "the FMU has it", kind="text", choices=("cs", "me")),
        "step": Param(1e-3, "communication step of co-simulation (the block samples at it)",
                      "s"),
    }

    # -- declaration ---------------------------------------------------------------------------
    def declare(self):
        path = pathlib.Path(self.p["path"]).expanduser()
        if not path.is_absolute():
            path = self.base_dir / path
        self.open_fmu(path, self.p["start_values"], self.p["interface"], self.p["step"])

    def open_fmu(self, path, start_values, interface, step, input_defaults=None,
                 param_names=None):
        """Read the FMU at ``path`` and declare the block's ports, states and sampling.

        ``input_defaults`` maps input port names to default values (undriven inputs);
        ``param_names`` maps the roles ``path``, ``start_values``, ``interface`` and ``step``
        to the parameter names errors should cite.
        """
        names = {"path": "path", "start_values": "start_values", "interface": "interface",
                 "step": "step", **(param_names or {})}
        self._param_names = names
        self.fmu_path = pathlib.Path(path)
        from .inspect import FmuError, check_fmu  # reads fmpy only when an FMU is used

        try:
            md = check_fmu(self.fmu_path)
        except FmuError as exc:
            raise ParamError(names["path"], str(exc),
                             "give the path of an FMI 2.0 .fmu file built for this platform "
                             "(relative paths start at the diagram's folder)") from exc
        if md.fmiVersion != "2.0":
            raise ParamError(names["path"], f"{self.fmu_path} is an FMI {md.fmiVersion} FMU; "
                             "only FMI 2.0 is supported", "export the model as FMI 2.0")
        self.md = md
        kinds = {"cs": md.coSimulation, "me": md.modelExchange}
        available = [k for k, v in kinds.items() if v is not None]
        interface = interface or available[0]
        if kinds[interface] is None:
            raise ParamError(names["interface"], f"{self.fmu_path.name} has no "
                             f"{'Co-Simulation' if interface == 'cs' else 'Model Exchange'} "
                             "interface", f"use interface: {available[0]}")
        self.interface = interface
        if interface == "me" and md.numberOfEventIndicators:
            raise ParamError(names["interface"], f"{self.fmu_path.name} has "
                             f"{md.numberOfEventIndicators} event indicators, which Model "
                             "Exchange in hrisim does not handle",
                             "use interface: cs" if md.coSimulation else "")
        self.step = float(np.asarray(step).reshape(-1)[0])
        if interface == "cs" and not (math.isfinite(self.step) and self.step > 0):
            raise ParamError(names["step"], f"the communication step must be positive, got "
                             f"{self.step}", "give e.g. step: 1 ms")
        self._declare_ports(input_defaults or {})
        self.state_variables = [d.variable.derivative for d in md.derivatives]
        self._starts = resolve_starts(md, self.fmu_path.name, start_values or {},
                                      names["start_values"])
        self.d.feedthrough = output_feedthrough(md, self.input_map, self.output_map,
                                                self.d.inputs)
        if interface == "cs":
            self.d.sampling = Sampling(self.step, 0.0)
        else:
            overrides = {vr: value for vr, _, value in self._starts}
            self.d.x0 = np.array([overrides.get(v.valueReference, start_number(v) or 0.0)
                                  for v in self.state_variables], dtype=float)
        self._binary: Fmi2Instance | None = None

    def _declare_ports(self, defaults: dict) -> None:
        names, md = self._param_names, self.md
        by_causality = {c: [v for v in md.modelVariables if v.causality == c]
                        for c in ("input", "output")}
        for causality, variables in by_causality.items():
            for v in variables:
                if v.type != "Real":
                    raise ParamError(names["path"], f"{causality} '{v.name}' of "
                                     f"{self.fmu_path.name} is {v.type}; only Real inputs and "
                                     "outputs can be ports", "")
        try:
            self.input_map = group_ports(by_causality["input"])
            self.output_map = group_ports(by_causality["output"])
        except ValueError as exc:
            raise ParamError(names["path"], str(exc), "rename the FMU's variables") from exc
        clash = {p.name for p in self.input_map} & {p.name for p in self.output_map}
        if clash:
            raise ParamError(names["path"], f"{sorted(clash)} would be both an input and an "
                             "output port", "rename the FMU's variables")
        self.d.inputs = {p.name: Port(p.size, p.unit, defaults.get(p.name))
                         for p in self.input_map}
        self.d.outputs = {p.name: Port(p.size, p.unit) for p in self.output_map}

    def state_names(self) -> list[str]:
        return [v.name for v in self.state_variables] if self.interface == "me" else []

    def describe(self) -> str:
        return f"{self.name} ({self.type_name}, {self.fmu_path.name}, {self.interface})"

    # -- the binary ----------------------------------------------------------------------------
    def _open_binary(self) -> Fmi2Instance:
        """The binary, loaded once; the exchange arrays' slices by port."""
        if self._binary is None:
            binary = Fmi2Instance(self.fmu_path, self.md, self.interface, self.name,
                                  [v for p in self.input_map for v in p.variables],
                                  [v for p in self.output_map for v in p.variables],
                                  len(self.state_variables), self._param_names)
            binary.load()
            self._u_slices, start = [], 0
            for p in self.input_map:
                self._u_slices.append((p.name, slice(start, start + p.size)))
                start += p.size
            self._y_slices, start = {}, 0
            for p in self.output_map:
                self._y_slices[p.name] = slice(start, start + p.size)
                start += p.size
            self._y_ports = {name: binary.y[sl] for name, sl in self._y_slices.items()}
            self._binary = binary
        return self._binary

    def _set_inputs(self, u: dict) -> None:
        binary = self._binary
        if binary.nu:
            for port, sl in self._u_slices:
                binary.u[sl] = u[port]
            binary.set_inputs()

    # -- a run ---------------------------------------------------------------------------------
    def start(self, t0: float) -> None:
        binary = self._open_binary()
        binary.instantiate(t0, self._starts)
        if self.interface == "cs":
            return
        info = binary.settle_discrete_states()
        if info.nextEventTimeDefined:
            raise ParamError(self._param_names["interface"], f"FMU block '{self.name}': the "
                             "FMU has time events, which Model Exchange in hrisim does not "
                             "handle", "use interface: cs")
        binary.enter_continuous_time_mode()
        if binary.nx:
            binary.read_states()
            self.d.x0[:] = binary.x[:binary.nx]
        self._state_set = False

    def output_numeric(self, t: float, u: dict) -> dict:
        if self.interface == "cs":
            return self._y_ports
        if self._binary.nx and not self._state_set:
            raise ParamError(self._param_names["interface"],
                             f"FMU block '{self.name}': this simulation engine does not pass "
                             "the states of Model Exchange FMUs to the block",
                             "use interface: cs")
        if u:
            self._set_inputs(u)
        self._binary.read_outputs()
        return self._y_ports

    # -- Co-Simulation: called by the master -------------------------------------------------
    def read_outputs(self) -> None:
        """Read the outputs at the current point; they are the block's until the next read."""
        self._binary.read_outputs()

    def set_inputs(self, u: dict) -> None:
        """Set the inputs (by port) that the next step holds."""
        self._set_inputs(u)

    def do_step(self, t: float) -> None:
        """fmi2DoStep from the communication point ``t`` to ``t + step``."""
        self._binary.do_step(t, self.step)

    def outputs_after_step(self) -> dict:
        """The outputs at the end of the last step, by port (not yet the block's outputs)."""
        return {name: self._binary.y_after_step[sl] for name, sl in self._y_slices.items()}

    # -- Model Exchange: called by the engine for opaque blocks with continuous states ---------
    def set_state_numeric(self, t: float, x) -> None:
        """Set the FMU's time and continuous states (before :meth:`output_numeric`)."""
        self._binary.set_time_and_states(t, x)
        self._state_set = True

    def derivative_numeric(self, t: float, u: dict) -> np.ndarray:
        """The state derivatives at the time and state set last, with inputs ``u``."""
        if u:
            self._set_inputs(u)
        return self._binary.read_derivatives().copy()

    def stop(self) -> None:
        if self._binary is not None:
            self._binary.free()
