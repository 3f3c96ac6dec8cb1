"""The solver families, one module each, behind :class:`~hrisim.core.solvers.base.Solver`.

========== ===================================== =========================================
method     module                                what it is
========== ===================================== =========================================
scipy      :mod:`.scipy_ivp`                     ``solve_ivp``, opaque blocks, state events
rk4, euler :mod:`.fixed_step`                    fixed step in Python, opaque blocks, events
casadi-rk4 :mod:`.casadi_rk4`                    fixed-step RK4 compiled whole in CasADi
cvodes     :mod:`.cvodes`                        SUNDIALS CVODES compiled whole in CasADi
========== ===================================== =========================================

They share a :class:`~.context.RunContext` (the tick grid, sample instants, opaque blocks,
events, the record); :mod:`hrisim.core.simulate` chooses one for a run. The events opaque
blocks keep themselves (an FMU in Model Exchange) are in :mod:`.opaque_events`: scipy
locates their crossings, scipy and the fixed-step loop stop at their time events and tell
them of accepted steps.
"""

from .base import Solver
from .casadi_rk4 import CasadiRK4Solver
from .cvodes import CvodesSolver
from .fixed_step import FixedStepSolver
from .scipy_ivp import ScipySolver

SOLVERS: dict[str, type[Solver]] = {"scipy": ScipySolver, "rk4": FixedStepSolver,
                                    "euler": FixedStepSolver, "casadi-rk4": CasadiRK4Solver,
                                    "cvodes": CvodesSolver}

__all__ = ["SOLVERS", "Solver"]
