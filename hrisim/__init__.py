"""hrisim: block-diagram co-simulation of robots that work next to people.

``hrisim.load(path, variant=None, set=None)`` reads and checks a YAML diagram;
``.simulate()`` runs it and returns signals by name (``res["robot.q"]``);
``hrisim.linearize(diagram, inputs, outputs, at=..., loop=...)`` gives python-control models;
``hrisim.sweep(diagram, grid=..., seeds=..., metrics=..., out=...)`` runs a study (a DataFrame).
"""

from .core.diagram import Diagram, load
from .core.errors import DiagramError, SimulationError
from .core.linearize import linearize
from .studies import sweep

__all__ = ["Diagram", "DiagramError", "SimulationError", "linearize", "load", "sweep"]
