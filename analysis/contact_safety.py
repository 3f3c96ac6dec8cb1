"""Was a contact with a person within the biomechanical limits? A run's HumanContact verdict.

Reads a run of a diagram with a ``HumanContact`` block: each contact is classified and its
peak force and pressure compared with the region's limits (:func:`metrics.contact_verdicts`;
ISO/TS 15066 limits no energy: its Annex A turns the energy transfer E = F^2 / (2 k) into
the speed limit), and the Annex A speed limit v_max = F_max / sqrt(mu k)
is computed twice, with the standard's robot mass m_R = M/2 + m_L and with the arm's
effective mass m_u = 1 / (u^T J M^-1 J^T u) at the point of contact in its direction of
motion u = -n, then compared with that point's speed when the contact starts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import metrics


def region_limits(table, region: str, limit_set: str = "iso_ts_15066",
                  area: str | None = None) -> metrics.ContactLimits:
    """The limits of ``region`` in ``limit_set`` of a body-region table; the pressure limits
    of the specific ``area`` (default: the region's lowest, its most sensitive area). A set
    that gives the region no pressure limit judges force only: pressure is ``not_judged``."""
    limits = table.limits(region, limit_set)
    pressure = limits.pressure
    if area is not None and area not in pressure:
        raise KeyError(f"region '{region}' has no pressure limit for area '{area}' in "
                       f"'{limit_set}'; it has: {', '.join(pressure) or 'none'}")
    stiffness = table.region(region).stiffness
    force = (limits.force.quasi_static, limits.force.transient)
    if not pressure:
        return metrics.ContactLimits(*force, None, None, stiffness, ("pressure",), limit_set)
    chosen = pressure[area] if area else min(pressure.values(), key=lambda p: p.quasi_static)
    return metrics.ContactLimits(*force, chosen.quasi_static, chosen.transient, stiffness,
                                 limit_set=limit_set)


@dataclass(frozen=True)
class SpeedLimit:
    """Annex A speed limits (m/s) with the two robot masses (kg), and the contact point's
    speed along u when the contact starts. The lower limit governs the speed check
    (``v_max``, ``governs`` names its mass); the simulated impact itself follows the arm's
    m_u, so ``v_arm`` is the speed at which the simulation's transient peak reaches F_max."""

    v_iso: float
    v_arm: float
    m_iso: float
    m_arm: float
    v_contact: float

    @property
    def governs(self) -> str:
        return "m_u (arm)" if self.v_arm < self.v_iso else "M/2 + m_L (ISO)"

    @property
    def v_max(self) -> float:
        return min(self.v_iso, self.v_arm)

    @property
    def within(self) -> bool:
        """v_contact <= v_max."""
        return self.v_contact <= self.v_max


@dataclass(frozen=True)
class Assessment:
    """A run's contacts against the limits of the region, with the speed limit at the first."""

    region: str
    verdicts: list
    speed: SpeedLimit | None
    window: float = metrics.TRANSIENT_WINDOW
    notes: tuple[str, ...] = ()  # what the limit set could not judge (ContactLimits.notes)
    not_judged: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        """Every check of every contact within its limit (a quantity not judged is not one)."""
        return all(v.passed for v in self.verdicts)

    def margin(self, quantity: str) -> float | None:
        """The worst peak of ``quantity`` over every contact and phase, in % of its limit
        (0 without contact); None when the limit set does not judge it."""
        if quantity in self.not_judged:
            return None
        return max((100 * c.ratio for v in self.verdicts for c in v.checks
                    if c.quantity == quantity), default=0.0)

    def summary(self) -> str:
        """E.g. 'chest: 62 % of the transient force limit' (the worst check of any contact),
        then what was not judged: '; pressure not judged (no limit in set my_lab)'."""
        notes = "".join(f"; {note}" for note in self.notes)
        if not self.verdicts:
            return f"{self.region}: no contact{notes}"
        worst = max((v.worst for v in self.verdicts), key=lambda c: c.ratio)
        open_ended = any(v.kind == "unclassified" for v in self.verdicts)
        return f"{self.region}: {worst}" + (
            f" (the run ends less than {self.window:g} s into a contact: run longer to "
            "classify it)" if open_ended else "") + notes


def _permissible_force(limits: metrics.ContactLimits, area_cm2: float) -> float:
    """Transient F_max, or p_max A when that is lower (F_max alone where the limit set has
    no pressure limit); 0 where a transient contact is not permissible, by force or by
    pressure (a null transient pressure limit is a prohibition, not a missing limit)."""
    if limits.force_transient is None:
        return 0.0
    if "pressure" in limits.not_judged:
        return limits.force_transient
    if limits.pressure_transient is None:
        return 0.0
    return min(limits.force_transient, limits.pressure_transient * area_cm2)


def speed_limit(block, q, qdot, limits: metrics.ContactLimits, payload: float = 0.0):
    """Annex A v_max of a HumanContact ``block`` (planar arm or URDF chain) at joint angles
    q, with the joint rates qdot giving the contact point's speed along u = -n. m_u comes
    from the contact point's own Jacobian, m_R = M/2 + m_L from the arm's moving mass M and
    the payload m_L. A clamped body cannot recoil: its m_H is taken as infinite
    (mu = m_R), as in the block's model."""
    model = block.model
    p = block.tunables()
    J = np.asarray(block.point(np.asarray(q, float), p)[1])
    normal = np.asarray(p["normal"], float) / np.linalg.norm(p["normal"])
    u = -normal
    m_arm = metrics.effective_mass(J, model.eval("M", q), u)
    m_iso = metrics.iso_robot_mass(model.moving_mass, payload)
    f_max = _permissible_force(limits, float(p["area"][0]))
    m_human = block.region.mass if block.p["mode"] == "free" else float("inf")
    k = block.region.stiffness
    return SpeedLimit(metrics.annex_a_speed_limit(f_max, k, m_human, m_iso),
                      metrics.annex_a_speed_limit(f_max, k, m_human, m_arm), m_iso, m_arm,
                      float(u @ J @ np.asarray(qdot, float)))


def assess(diagram, res, block: str = "human", robot: str = "robot",
           limit_set: str = "iso_ts_15066", area: str | None = None,
           window: float = metrics.TRANSIENT_WINDOW) -> Assessment:
    """The verdict on every contact of ``block`` in run ``res`` of ``diagram``; the speed
    limit at the first contact from ``robot.q`` and ``robot.qdot`` (logged)."""
    contact = diagram.blocks[block]
    limits = region_limits(contact.table, contact.p["region"], limit_set, area)
    force = res[f"{block}.force"].reshape(-1)
    verdicts = metrics.contact_verdicts(res.time, force, limits, res[f"{block}.pressure"],
                                        window)
    speed = None
    if verdicts:
        start = max(metrics.contact_intervals(res.time, force)[0][0] - 1, 0)
        speed = speed_limit(contact, res[f"{robot}.q"][start], res[f"{robot}.qdot"][start],
                            limits)
    return Assessment(contact.p["region"], verdicts, speed, window, limits.notes(),
                      limits.not_judged)
