"""Seeded measurement noise."""

from __future__ import annotations

import numpy as np

from hrisim.core.block import Param, ParamError, Port, TableSource
from hrisim.core.registry import register

from .discrete import SAMPLING_PARAMS, sampling


@register
class NoiseSource(TableSource):
    """Gaussian white noise, sampled and held.

    Outputs: ``y`` (size of ``std``).
    Equation: y(t) = mean + std * w_k for t_k <= t < t_k+1, w_k ~ N(0, I) drawn from ``seed``.
    """

    type_name = "NoiseSource"
    summary = "seeded Gaussian noise y = mean + std w_k, held for one period"
    params = {
        "std": Param(doc="standard deviation per channel"),
        "mean": Param(0.0, "mean per channel"),
        "seed": Param(0, "seed of the random generator (recorded in the manifest)", kind="count",
                      maximum=2**63 - 1),
        **SAMPLING_PARAMS,
    }

    def declare(self):
        std = np.atleast_1d(self.p["std"])
        if np.any(std < 0):
            raise ParamError("std", "a standard deviation is negative", "give std >= 0")
        self.d.outputs = {"y": Port(std.size)}
        self.d.sampling = sampling(self)

    def table(self, n_samples: int) -> np.ndarray:
        rng = np.random.default_rng(self.p["seed"])
        width = self.d.outputs["y"].size
        draws = rng.standard_normal((n_samples, width))
        return np.atleast_1d(self.p["mean"]) + np.atleast_1d(self.p["std"]) * draws
