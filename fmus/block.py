"""An FMI 2.0 FMU as a diagram block: Co-Simulation stepped at a communication period, or
Model Exchange with the FMU's continuous states integrated by the engine.

Ports come from the model description: the scalar Real input and output variables, grouped
into vectors by name (``q[1]``, ``q[2]``, ``q[3]`` or ``q1``, ``q2``, ``q3`` -> port ``q`` of
size 3).  The binary's ``fmi2*`` functions are called directly through ctypes with arrays
allocated once per block, so a communication step costs a few microseconds.
"""

from __future__ import annotations

import collections
import ctypes
import math
import pathlib
import re
import shutil
import tempfile
import weakref
from dataclasses import dataclass

import numpy as np

from hrisim.core.block import OpaqueBlock, Param, ParamError, Port, Sampling
from hrisim.core.errors import did_you_mean
from hrisim.core.registry import register
from hrisim.core.units import UnitError, parse

_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_FMI_WARNING = 1
_LOG_LINES = 20
_BRACKET = re.compile(r"^(.*)\[(\d+(?:,\d+)*)\]$")
_TRAILING = re.compile(r"^(.*?[^\d])(\d+)$")
_SETTABLE_CAUSALITIES = ("parameter", "input", "output", "local", "calculatedParameter")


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


@dataclass(frozen=True)
class PortMap:
    """One port of the block: its name and the FMU variables of its elements, in order."""

    name: str
    variables: tuple

    @property
    def size(self) -> int:
        return len(self.variables)

    @property
    def unit(self) -> str | None:
        units = {v.unit for v in self.variables}
        return units.pop() if len(units) == 1 else None


def _index_key(text: str) -> tuple[int, ...]:
    return tuple(int(i) for i in text.split(","))


def _bracket_groups(variables) -> dict[str, list]:
    """Variables named ``base[i]`` (or ``base[i,j]``) by base, in index order."""
    groups: dict[str, list] = {}
    for v in variables:
        m = _BRACKET.match(v.name)
        if m:
            groups.setdefault(m[1], []).append((_index_key(m[2]), v))
    return {base: [v for _, v in sorted(members, key=lambda iv: iv[0])]
            for base, members in groups.items()}


def _port_name(base: str) -> str:
    name = re.sub(r"\W", "_", base, flags=re.ASCII).strip("_") or "port"
    return "_" + name if name[0].isdigit() else name


def group_ports(variables) -> list[PortMap]:
    """Scalar variables grouped into vector ports by name, in order of first appearance.

    ``q[1]..q[n]`` (any bracketed index, sorted) form port ``q``; ``q1..qn`` form port ``q``
    when the trailing numbers are exactly 1..n with n >= 2 and nothing else is called ``q``;
    any other variable is a port of size 1.  Port names are made legal identifiers
    (``arm.q[1]`` -> ``arm_q``).
    """
    variables = list(variables)
    bracketed = _bracket_groups(variables)
    plain = [v for v in variables if not _BRACKET.match(v.name)]
    plain_names = {v.name for v in plain}
    numbered: dict[str, list] = {}
    for v in plain:
        m = _TRAILING.match(v.name)
        if m:
            numbered.setdefault(m[1], []).append((int(m[2]), v))
    trailing = {}
    for base, members in numbered.items():
        indices = sorted(i for i, _ in members)
        if len(members) >= 2 and indices == list(range(1, len(members) + 1)) \
                and base not in plain_names and base not in bracketed:
            trailing[base] = [v for _, v in sorted(members, key=lambda iv: iv[0])]
    member_of = {}
    for groups in (bracketed, trailing):
        for base, members in groups.items():
            for v in members:
                member_of[v.name] = (base, members)
    ports: dict[str, PortMap] = {}
    for v in variables:
        base, members = member_of.get(v.name, (v.name, [v]))
        name = _port_name(base)
        if name in ports:
            if ports[name].variables[0] is members[0]:
                continue
            raise ValueError(f"FMU variables '{ports[name].variables[0].name}' and '{v.name}' "
                             f"both map to the port name '{name}'")
        ports[name] = PortMap(name, tuple(members))
    return list(ports.values())


def _start_number(v) -> float | None:
    if v.start is None:
        return None
    if v.type == "Boolean":
        return 1.0 if str(v.start).strip().lower() in ("true", "1") else 0.0
    try:
        return float(v.start)
    except (TypeError, ValueError):
        return None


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


@register
class Fmu(OpaqueBlock):
    """An FMI 2.0 FMU (Co-Simulation or Model Exchange).

    Inputs: the FMU's Real input variables, grouped into vectors by name (``tau[1..3]`` or
    ``tau1..tau3`` -> ``tau``, size 3).  Outputs: its Real output variables, grouped the same
    way.  ``hrisim fmu check FILE`` lists them.

    Co-Simulation (``interface: cs``) samples at the communication step h (``step``).  At
    every communication instant t_k = k h, in this order:

        1. the outputs become the values read after the previous step, i.e. the FMU's
           values at t_k (at t_0: the values after initialisation);
        2. the inputs are set to their values just before the instant, u(t_k-);
        3. fmi2DoStep(t_k, h) advances the FMU to t_k + h, and its outputs are read and
           kept for step 1 of the next instant.

    The outputs hold between instants.  There is no direct feedthrough: an input sampled at
    t_k reaches the outputs at t_k+1, exactly one communication step of delay, and an
    output y(t_k) is the FMU's value at t_k.  In a loop (plant FMU -> controller -> plant
    FMU) this is the exchange of a sampled-data loop whose input is sampled just before
    each instant: the input applied over [t_k, t_k+1) was computed from y(t_k-1).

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
        self.model_identifier = kinds[interface].modelIdentifier
        if interface == "me" and md.numberOfEventIndicators:
            raise ParamError(names["interface"], f"{self.fmu_path.name} has "
                             f"{md.numberOfEventIndicators} event indicators, which Model "
                             "Exchange in hrisim does not handle",
                             "use interface: cs" if md.coSimulation else "")
        self.step = float(np.asarray(step).reshape(-1)[0])
        if interface == "cs" and not (math.isfinite(self.step) and self.step > 0):
            raise ParamError(names["step"], f"the communication step must be positive, got "
                             f"{self.step}", "give e.g. step: 1 ms")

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
        defaults = input_defaults or {}
        self.d.inputs = {p.name: Port(p.size, p.unit, defaults.get(p.name))
                         for p in self.input_map}
        self.d.outputs = {p.name: Port(p.size, p.unit) for p in self.output_map}

        self.state_variables = [d.variable.derivative for d in md.derivatives]
        self._starts = self._resolve_starts(start_values or {})
        if interface == "cs":
            self.d.feedthrough = {p.name: () for p in self.output_map}
            self.d.sampling = Sampling(self.step, 0.0)
        else:
            self.d.feedthrough = self._me_feedthrough()
            overrides = {vr: value for vr, _, value in self._starts}
            self.d.x0 = np.array([overrides.get(v.valueReference, _start_number(v) or 0.0)
                                  for v in self.state_variables], dtype=float)
        self._holder: dict = {}
        self._unzip_dir: str | None = None

    def _me_feedthrough(self) -> dict[str, tuple[str, ...]]:
        port_of = {v.name: p.name for p in self.input_map for v in p.variables}
        unknowns = {u.variable.name: u for u in self.md.outputs}
        feeds = {}
        for p in self.output_map:
            inputs: set[str] = set()
            for v in p.variables:
                unknown = unknowns.get(v.name)
                if unknown is None or unknown.dependencies is None:
                    inputs.update(port_of.values())
                else:
                    inputs.update(port_of[d.name] for d in unknown.dependencies
                                  if d.name in port_of)
            feeds[p.name] = tuple(i for i in self.d.inputs if i in inputs)
        return feeds

    def _resolve_starts(self, start_values) -> list[tuple[int, str, float]]:
        """``[(value reference, type, value)]`` from the ``start_values`` mapping."""
        param = self._param_names["start_values"]
        if not isinstance(start_values, dict):
            raise ParamError(param, "start_values must map FMU variable names to values",
                             "write start_values: {m1: 4.5, q: [0.1, 0.2, 0.3]}")
        variables = {v.name: v for v in self.md.modelVariables}
        groups = _bracket_groups(self.md.modelVariables)
        out = []
        for key, value in start_values.items():
            key = str(key)
            if key in variables:
                targets = [variables[key]]
            elif key in groups:
                targets = groups[key]
            else:
                raise ParamError(param, f"{self.fmu_path.name} has no variable '{key}'",
                                 did_you_mean(key, list(variables) + list(groups)))
            try:
                values = np.asarray(float(value) if isinstance(value, bool) else parse(value),
                                    dtype=float).reshape(-1)
            except UnitError as exc:
                raise ParamError(param, f"start value of '{key}': {exc}",
                                 "give a number or a list of numbers") from exc
            if values.size not in (1, len(targets)):
                raise ParamError(param, f"'{key}' has {len(targets)} elements but "
                                 f"{values.size} start values were given",
                                 f"give 1 or {len(targets)} values")
            for v, number in zip(targets, np.broadcast_to(values, (len(targets),))):
                self._check_settable(param, v)
                if v.type in ("Integer", "Enumeration") and number != int(number):
                    raise ParamError(param, f"'{v.name}' is an Integer; {number} is not",
                                     "give a whole number")
                out.append((v.valueReference, v.type, float(number)))
        return out

    def _check_settable(self, param: str, v) -> None:
        if v.type not in ("Real", "Integer", "Boolean", "Enumeration"):
            raise ParamError(param, f"'{v.name}' is a {v.type} variable; only Real, Integer "
                             "and Boolean start values can be set", "")
        calculated = v.initial == "calculated" or (
            v.initial is None and v.causality in ("output", "local", "calculatedParameter"))
        if v.variability == "constant" or v.causality not in _SETTABLE_CAUSALITIES or \
                calculated:
            raise ParamError(param, f"'{v.name}' ({v.causality}, {v.variability}"
                             f"{', calculated' if calculated else ''}) is computed by the FMU "
                             "and has no start value to set",
                             "set a parameter, an input or a state of the FMU")

    def state_names(self) -> list[str]:
        return [v.name for v in self.state_variables] if self.interface == "me" else []

    def describe(self) -> str:
        return f"{self.name} ({self.type_name}, {self.fmu_path.name}, {self.interface})"

    # -- the binary ----------------------------------------------------------------------------
    def _load(self) -> None:
        """Unzip the FMU and load its library once; allocate the exchange arrays."""
        if self._holder.get("fmu") is not None:
            return
        import fmpy
        from fmpy import extract
        from fmpy.fmi2 import (
            FMU2Model,
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self._unzip_dir = tempfile.mkdtemp(prefix="hrisim-fmu-")
        weakref.finalize(self, _cleanup, self._holder, self._unzip_dir)
        try:
            extract(str(self.fmu_path), unzipdir=self._unzip_dir)
            cls = FMU2Slave if self.interface == "cs" else FMU2Model
            fmu = cls(guid=self.md.guid, unzipDirectory=self._unzip_dir,
                      modelIdentifier=self.model_identifier, instanceName=self.name)
        except Exception as exc:  # fmpy raises bare Exceptions for unloadable libraries
            raise ParamError(self._param_names["path"], f"FMU block '{self.name}': cannot load "
                             f"{self.fmu_path}: {exc}", "rebuild the FMU for this platform") \
                from exc
        self._holder["fmu"] = fmu
        self._log: collections.deque[str] = collections.deque(maxlen=_LOG_LINES)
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

        def array(ctype, values):
            return (ctype * max(len(values), 1))(*values)

        self._u_vr = array(ctypes.c_uint, [v.valueReference for p in self.input_map
                                           for v in p.variables])
        self._y_vr = array(ctypes.c_uint, [v.valueReference for p in self.output_map
                                           for v in p.variables])
        self._nu = sum(p.size for p in self.input_map)
        self._ny = sum(p.size for p in self.output_map)
        self._nx = len(self.state_variables)
        double_p = ctypes.POINTER(ctypes.c_double)
        self._u = np.zeros(max(self._nu, 1))
        self._y = np.zeros(max(self._ny, 1))
        self._y_next = np.zeros(max(self._ny, 1))
        self._x = np.zeros(max(self._nx, 1))
        self._dx = np.zeros(max(self._nx, 1))
        self._u_ptr, self._y_ptr, self._y_next_ptr, self._x_ptr, self._dx_ptr = (
            a.ctypes.data_as(double_p) for a in (self._u, self._y, self._y_next, self._x,
                                                 self._dx))
        self._u_slices, start = [], 0
        for p in self.input_map:
            self._u_slices.append((p.name, slice(start, start + p.size)))
            start += p.size
        self._y_ports, start = {}, 0
        for p in self.output_map:
            self._y_ports[p.name] = self._y[start:start + p.size]
            start += p.size

    def _fail(self, function: str, status, param: str = "path"):
        fix = {"start_values": "check the start values against 'hrisim fmu check FILE'"}.get(
            param, "see the FMU's log above")
        raise FmuCallError(self._param_names.get(param, param), self.name, function, status,
                           list(self._log), fix)

    def _call(self, function: str, *args, param: str = "path"):
        status = self._fn[function](*args)
        if status > _FMI_WARNING:
            self._fail(function, status, param)

    def _set_inputs(self, u: dict) -> None:
        if not self._nu:
            return
        for port, sl in self._u_slices:
            self._u[sl] = u[port]
        status = self._fn["fmi2SetReal"](self._c, self._u_vr, self._nu, self._u_ptr)
        if status > _FMI_WARNING:
            self._fail("fmi2SetReal (inputs)", status)

    def _apply_starts(self) -> None:
        for vr, kind, value in self._starts:
            ref = (ctypes.c_uint * 1)(vr)
            if kind == "Real":
                self._call("fmi2SetReal", self._c, ref, 1, (ctypes.c_double * 1)(value),
                           param="start_values")
            elif kind == "Boolean":
                self._call("fmi2SetBoolean", self._c, ref, 1, (ctypes.c_int * 1)(int(value)),
                           param="start_values")
            else:
                self._call("fmi2SetInteger", self._c, ref, 1, (ctypes.c_int * 1)(int(value)),
                           param="start_values")

    # -- a run ---------------------------------------------------------------------------------
    def start(self, t0: float) -> None:
        self._load()
        fmu = self._holder["fmu"]
        if fmu.component is not None:  # a run that was not stopped
            self.stop()
        self._log.clear()
        try:
            fmu.instantiate(callbacks=self._callbacks)
        except Exception:
            fmu.component = None
            self._fail("fmi2Instantiate", None)
        self._c = fmu.component
        self._call("fmi2SetupExperiment", self._c, 0, 0.0, float(t0), 0, 0.0)
        self._apply_starts()
        self._call("fmi2EnterInitializationMode", self._c, param="start_values")
        self._call("fmi2ExitInitializationMode", self._c, param="start_values")
        if self.interface == "cs":
            self._call("fmi2GetReal", self._c, self._y_vr, self._ny, self._y_ptr)
            self._stepped = False
            return
        from fmpy.fmi2 import fmi2EventInfo

        info = fmi2EventInfo()
        for _ in range(1000):
            self._call("fmi2NewDiscreteStates", self._c, ctypes.byref(info))
            if info.terminateSimulation:
                self._fail("fmi2NewDiscreteStates (the FMU asked to terminate)", 0)
            if not info.newDiscreteStatesNeeded:
                break
        if info.nextEventTimeDefined:
            raise ParamError(self._param_names["interface"], f"FMU block '{self.name}': the "
                             "FMU has time events, which Model Exchange in hrisim does not "
                             "handle", "use interface: cs")
        self._call("fmi2EnterContinuousTimeMode", self._c)
        if self._nx:
            self._call("fmi2GetContinuousStates", self._c, self._x_ptr, self._nx)
            self.d.x0[:] = self._x[:self._nx]
        self._state_set = False

    def output_numeric(self, t: float, u: dict) -> dict:
        if self.interface == "cs":
            return self._y_ports
        if self._nx and not self._state_set:
            raise ParamError(self._param_names["interface"],
                             f"FMU block '{self.name}': this simulation engine does not pass "
                             "the states of Model Exchange FMUs to the block",
                             "use interface: cs")
        if u:
            self._set_inputs(u)
        status = self._fn["fmi2GetReal"](self._c, self._y_vr, self._ny, self._y_ptr)
        if status > _FMI_WARNING:
            self._fail("fmi2GetReal (outputs)", status)
        return self._y_ports

    def update_numeric(self, t: float, u: dict) -> None:
        """One communication step (co-simulation): see the class docstring for the order."""
        if self.interface != "cs":
            return
        if self._stepped:
            self._y[:] = self._y_next
        self._set_inputs(u)
        fn, c = self._fn, self._c
        status = fn["fmi2DoStep"](c, t, self.step, 1)
        if status > _FMI_WARNING:
            self._fail(f"fmi2DoStep(t = {t:.9g} s, h = {self.step:g} s)", status)
        status = fn["fmi2GetReal"](c, self._y_vr, self._ny, self._y_next_ptr)
        if status > _FMI_WARNING:
            self._fail("fmi2GetReal (outputs)", status)
        self._stepped = True

    # -- Model Exchange: called by the engine for opaque blocks with continuous states ---------
    def set_state_numeric(self, t: float, x) -> None:
        """Set the FMU's time and continuous states (before :meth:`output_numeric`)."""
        fn, c = self._fn, self._c
        status = fn["fmi2SetTime"](c, t)
        if status > _FMI_WARNING:
            self._fail("fmi2SetTime", status)
        if self._nx:
            self._x[:self._nx] = x
            status = fn["fmi2SetContinuousStates"](c, self._x_ptr, self._nx)
            if status > _FMI_WARNING:
                self._fail("fmi2SetContinuousStates", status)
        self._state_set = True

    def derivative_numeric(self, t: float, u: dict) -> np.ndarray:
        """The state derivatives at the time and state set last, with inputs ``u``."""
        if u:
            self._set_inputs(u)
        status = self._fn["fmi2GetDerivatives"](self._c, self._dx_ptr, self._nx)
        if status > _FMI_WARNING:
            self._fail("fmi2GetDerivatives", status)
        return self._dx[:self._nx].copy()

    def stop(self) -> None:
        fmu = self._holder.get("fmu")
        if fmu is None or fmu.component is None:
            return
        self._fn["fmi2Terminate"](fmu.component)  # may fail after an error; freed anyway
        self._fn["fmi2FreeInstance"](fmu.component)
        fmu.component = None
        self._c = None
