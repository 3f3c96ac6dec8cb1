"""Solver settings of a run, read from the diagram's ``solver:`` section and the command line."""

from __future__ import annotations

from dataclasses import dataclass, fields

from .errors import DiagramError, Problem, did_you_mean
from .units import UnitError, parse

METHODS = ("auto", "cvodes", "casadi-rk4", "scipy", "rk4", "euler")
SCIPY_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
MASTERS = ("jacobi", "gauss-seidel")
CHOICES = {"method": METHODS, "scipy_method": SCIPY_METHODS, "master": MASTERS}


@dataclass
class SolverSettings:
    """How a diagram is integrated.

    ``method``: ``auto`` (the fastest accurate mode for the diagram), ``cvodes`` (CasADi's
    variable-step integrator), ``casadi-rk4`` (fixed-step RK4 run entirely inside CasADi),
    ``scipy`` (``solve_ivp`` with ``scipy_method``), ``rk4`` or ``euler`` (fixed step ``step``).
    ``master``: how Co-Simulation FMUs exchange, ``jacobi`` or ``gauss-seidel`` (see
    :mod:`hrisim.fmus.master`).
    """

    method: str = "auto"
    scipy_method: str = "RK45"
    rtol: float = 1e-8
    atol: float = 1e-10
    step: float = 1e-3
    t_end: float = 10.0
    log_step: float = 1e-3
    master: str = "jacobi"

    @classmethod
    def from_mapping(cls, values: dict, file: str = "<diagram>", lines=None) -> SolverSettings:
        settings, problems = cls(), []
        units = {"step": "s", "t_end": "s", "log_step": "s"}
        for key, value in values.items():
            line = (lines or {}).get(key)
            if key not in {f.name for f in fields(cls)}:
                problems.append(Problem(file, line, f"solver.{key}", f"unknown key '{key}'",
                                        did_you_mean(key, [f.name for f in fields(cls)])))
                continue
            if key in CHOICES:
                choices = CHOICES[key]
                if value not in choices:
                    problems.append(Problem(file, line, f"solver.{key}",
                                            f"'{value}' is not a {key}",
                                            f"use one of: {', '.join(choices)}"))
                    continue
                setattr(settings, key, value)
                continue
            try:
                number = float(parse(value, units.get(key)))
            except (UnitError, TypeError, ValueError) as exc:
                problems.append(Problem(file, line, f"solver.{key}", str(exc),
                                        "give a positive number (with a unit, e.g. 1 ms)"))
                continue
            if number <= 0:
                problems.append(Problem(file, line, f"solver.{key}", f"{key} must be > 0",
                                        "give a positive number"))
                continue
            setattr(settings, key, number)
        if problems:
            raise DiagramError(problems)
        return settings
