"""The arm of a run: its model (from the manifest) and its link frames over time.

A run's arm is the block with a ``model`` parameter whose ``q`` output is logged. Its link
frames come from the model's own forward kinematics: the origin of link ``k`` is
:math:`p_{k-1}(q)` (point at ``s = 0`` on link ``k``) and the tool point is the point at
``s = l_n`` on the last link, for planar arms
:math:`p_k = \\sum_{i \\le k} l_i (\\cos\\varphi_i, \\sin\\varphi_i)`,
:math:`\\varphi_i = q_1 + \\dots + q_i`. Frames are returned as 3-D points (``z = 0`` for a
planar arm) so that a spatial arm fits the same drawing. A contact block on the arm adds its
point (``s`` along its link, by the same kinematics), its logged force and its wall.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .rundir import Run, RunDirError


@dataclass
class Contact:
    """A contact block's point (``s`` along ``link``), its logged force ``F`` (``T x 2``,
    N, or None) and its wall ``(position, unit normal)`` (or None)."""

    block: str
    link: int
    s: float
    force: np.ndarray | None
    wall: tuple[np.ndarray, np.ndarray] | None


@dataclass
class Arm:
    """The arm block ``block`` of a run, its kinematic ``model``, its joint targets and the
    contact on it."""

    block: str
    model: object
    q: np.ndarray
    q_target: np.ndarray | None
    contact: Contact | None = None

    def contact_points(self, q: np.ndarray) -> np.ndarray:
        """The contact point for each row of ``q``, shape ``(T, 3)``."""
        f = self.model.point_function(self.contact.link).map(len(np.atleast_2d(q)))
        planar = np.array(f(np.atleast_2d(q).T, self.model.theta, self.contact.s)).T
        return np.column_stack([planar, np.zeros(len(planar))])

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Joint origins and tool point for each row of ``q``: shape ``(T, n + 1, 3)``."""
        q = np.atleast_2d(q)
        n, theta = self.model.n, self.model.theta
        columns = []
        for link in range(1, n + 1):
            f = self.model.point_function(link).map(len(q))
            columns.append(np.array(f(q.T, theta, 0.0)).T)
        tip = self.model.point_function(n).map(len(q))
        columns.append(np.array(tip(q.T, theta, self.model.params.lengths[-1])).T)
        planar = np.stack(columns, axis=1)
        return np.concatenate([planar, np.zeros(planar.shape[:2] + (1,))], axis=2)

    @property
    def reach(self) -> float:
        return float(np.sum(self.model.params.lengths))


def find_arm(run: Run) -> Arm:
    """The run's arm, or :class:`RunDirError` saying why there is none."""
    from ..blocks.robot.model import arm_model
    from ..blocks.robot.params import load_robot

    parameters = run.manifest.get("parameters") or {}
    base = Path(run.manifest.get("diagram", ".")).parent
    for block, params in parameters.items():
        if isinstance(params, dict) and "model" in params and f"{block}.q" in run.signals:
            try:
                model = arm_model(load_robot(params["model"], base))
            except ValueError as exc:
                raise RunDirError(f"{run.path}: the model of {block} ({params['model']}) "
                                  f"cannot be loaded: {exc}") from None
            q = run.signals[f"{block}.q"]
            if q.shape[1] != model.n:
                raise RunDirError(f"{run.path}: {block}.q has {q.shape[1]} elements but its "
                                  f"model {model.n} joints")
            return Arm(block, model, q, _joint_target(parameters, model.n),
                       _contact(run, parameters, model))
    raise RunDirError(f"{run.path}: no arm to draw; the run must log the q output of a block "
                      "with a robot model (e.g. 'log: [robot.q]')")


def _joint_target(parameters: dict, n: int) -> np.ndarray | None:
    for params in parameters.values():
        target = params.get("q_des") if isinstance(params, dict) else None
        if target is not None and np.size(target) == n:
            return np.asarray(target, dtype=float).ravel()
    return None


def _contact(run: Run, parameters: dict, model) -> Contact | None:
    """The first ContactForce-like block (``profile`` and ``F`` parameters) on the arm."""
    for block, params in parameters.items():
        if isinstance(params, dict) and {"profile", "F", "link"} <= params.keys():
            link = int(params["link"] or model.n)
            s = params.get("s")
            s = float(model.params.lengths[link - 1] if s is None else s)
            force = run.signals.get(f"{block}.F")
            wall = None
            if params["profile"] == "wall":
                normal = np.asarray(params["normal"], dtype=float)
                wall = (np.asarray(params["position"], dtype=float),
                        normal / np.linalg.norm(normal))
            return Contact(block, link, s, force, wall)
    return None
