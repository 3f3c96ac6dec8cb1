"""hrisim: block-diagram co-simulation of robots that work next to people.

``hrisim.load(path, variant=None, set=None)`` reads and checks a YAML diagram;
``.simulate()`` runs it and returns signals by name (``res["robot.q"]``).
"""

from .core.diagram import Diagram, load
from .core.errors import DiagramError, SimulationError

__all__ = ["Diagram", "DiagramError", "SimulationError", "load"]
