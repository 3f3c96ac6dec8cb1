"""hrisim: block-diagram co-simulation of robots that work next to people.

``hrisim.load(path, variant=None, set=None)`` reads and checks a YAML diagram;
``.simulate()`` runs it and returns signals by name (``res["robot.q"]``);
``hrisim.linearize(diagram, inputs, outputs, at=..., loop=...)`` gives python-control models.
"""

from .core.diagram import Diagram, load
from .core.errors import DiagramError, SimulationError
from .core.linearize import linearize

__all__ = ["Diagram", "DiagramError", "SimulationError", "linearize", "load"]
