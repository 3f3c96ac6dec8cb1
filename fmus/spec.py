"""Description of a CasADi ODE model to be exported as an FMU."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import casadi
import numpy as np

CS_STEP_NAME = "cs_step"
"""Name of the FMU parameter holding the internal co-simulation step."""

_NAME = re.compile(r"[A-Za-z_]\w*(\[\d+(,\d+)*\])?(\.[A-Za-z_]\w*(\[\d+(,\d+)*\])?)*", re.ASCII)


@dataclass(frozen=True)
class FmuModelSpec:
    """An ODE ``xdot = ode(x, u, p)`` with outputs ``y = output(x, u, p)``.

    Parameters
    ----------
    model_name : str
        Model name; sanitised to a C identifier it is also the FMI ``modelIdentifier``.
    description : str
        One-line description written into the model description.
    ode, output : casadi.Function
        Functions of ``(x, u, p)``, all dense column vectors, returning ``xdot`` and ``y``.
        They are evaluated symbolically with ``SX``, so MX functions work if they can be
        expanded.
    state_names, input_names, output_names, parameter_names : list of str
        FMI variable names under the "structured" convention, e.g. ``"q[1]"``.  An output
        may carry the name of a state if the output function returns that state unchanged;
        the state variable is then exposed with causality "output".
    x0, u0, p0 : numpy.ndarray
        Start values of states, inputs and parameters.
    units : dict of str to str, optional
        Unit of a variable, by variable name (states, ``der(...)`` derivatives, inputs,
        outputs, parameters, ``cs_step``).
    cs_step : float, optional
        Internal fixed step of the RK4 integrator of ``fmi2DoStep``; the FMU exposes it as
        the fixed parameter ``cs_step``.

    Raises
    ------
    TypeError
        If ``ode`` or ``output`` is not a ``casadi.Function``.
    ValueError
        If sizes, names or values are inconsistent.
    """

    model_name: str
    description: str
    ode: casadi.Function
    output: casadi.Function
    state_names: list[str]
    x0: np.ndarray
    input_names: list[str]
    u0: np.ndarray
    output_names: list[str]
    parameter_names: list[str]
    p0: np.ndarray
    units: dict[str, str] = field(default_factory=dict)
    cs_step: float = 1e-3

    def __post_init__(self):
        for attr, names in (("x0", self.state_names), ("u0", self.input_names),
                            ("p0", self.parameter_names)):
            value = np.array(getattr(self, attr), dtype=float).reshape(-1)
            if value.size != len(names):
                raise ValueError(f"{attr} has {value.size} values for {len(names)} names")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{attr} must be finite")
            value.flags.writeable = False
            object.__setattr__(self, attr, value)
        if not self.state_names:
            raise ValueError("the model needs at least one state")
        if not re.sub(r"\W", "", self.model_name, flags=re.ASCII):
            raise ValueError(f"model name {self.model_name!r} has no identifier characters")
        if not (np.isfinite(self.cs_step) and self.cs_step > 0):
            raise ValueError(f"cs_step must be positive, got {self.cs_step}")
        sizes = (len(self.state_names), len(self.input_names), len(self.parameter_names))
        _check_function("ode", self.ode, sizes, len(self.state_names))
        _check_function("output", self.output, sizes, len(self.output_names))
        self._check_names()
        x, _, _, _, y = self.expressions()
        for k, name in enumerate(self.output_names):
            if name in self.state_names and not casadi.is_equal(
                    y[k], x[self.state_names.index(name)]):
                raise ValueError(f"output {name!r} has the name of a state but is not equal to it")

    def expressions(self):
        """Evaluate the model symbolically.

        Returns
        -------
        x, u, p, xdot, y : casadi.SX
            Symbolic states, inputs and parameters and the dense column vectors of the state
            derivatives and outputs.
        """
        x = casadi.SX.sym("x", len(self.state_names))
        u = casadi.SX.sym("u", len(self.input_names))
        p = casadi.SX.sym("p", len(self.parameter_names))
        xdot = casadi.densify(self.ode(x, u, p))
        y = casadi.densify(self.output(x, u, p))
        return x, u, p, xdot, y

    @property
    def model_identifier(self) -> str:
        """The model name as a C identifier, used as FMI ``modelIdentifier``."""
        ident = re.sub(r"\W", "_", self.model_name, flags=re.ASCII)
        return "_" + ident if ident[0].isdigit() else ident

    def _check_names(self):
        states = set(self.state_names)
        own = [n for n in self.output_names if n not in states]
        names = self.state_names + self.input_names + own + self.parameter_names + [CS_STEP_NAME]
        for name in names:
            if not _NAME.fullmatch(name):
                raise ValueError(f"{name!r} is not a legal structured FMI variable name")
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates or len(set(self.output_names)) != len(self.output_names):
            raise ValueError(f"duplicate variable names: {duplicates or self.output_names}")
        known = set(names) | {f"der({n})" for n in self.state_names}
        unknown = sorted(set(self.units) - known)
        if unknown:
            raise ValueError(f"units given for unknown variables: {unknown}")
        if not all(isinstance(u, str) and u for u in self.units.values()):
            raise ValueError("units must be non-empty strings")


def _check_function(label, f, sizes, n_out):
    if not isinstance(f, casadi.Function):
        raise TypeError(f"{label} must be a casadi.Function")
    if f.n_in() != 3 or f.n_out() != 1:
        raise ValueError(f"{label} must map (x, u, p) to one output")
    for i, n in enumerate(sizes):
        if not f.sparsity_in(i).is_dense():
            raise ValueError(f"{label} input {i} must be dense")
        if f.size_in(i) != (n, 1) and n > 0:
            raise ValueError(f"{label} input {i} has shape {f.size_in(i)}, expected ({n}, 1)")
        if n == 0 and f.numel_in(i) != 0:
            raise ValueError(f"{label} input {i} must be empty")
    if f.size_out(0) != (n_out, 1) and not (n_out == 0 and f.numel_out(0) == 0):
        raise ValueError(f"{label} output has shape {f.size_out(0)}, expected ({n_out}, 1)")
