"""The hrisim block library: sources, math, continuous, discrete, noise, robot and control."""

from hrisim.fmus import block as fmu_block  # noqa: F401  (the Fmu block type)

from . import callback, continuous, discrete, math, noise, robot, sources  # noqa: F401
