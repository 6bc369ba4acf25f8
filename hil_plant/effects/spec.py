"""What an effect module declares: ``EFFECT = Effect(id=..., description=..., roles=...)``, and the
units of a drive (:class:`Motion`) that a rig names when it attaches an effect of its speed or force.

The contract of an effect module (``hil_plant.effects``), where an extender looks first:

1. The module docstring gives the effect's equations, symbols and units, and its null values.
2. Its physics: the effect's equations as numba functions of plain numbers.
3. Its forms: templates for the sites of a rig's equations (``hil_plant.models.compose``), each with
   its site's signature, reading parameters and states through global names (*roles*), ``p[ROLE]``,
   set to 0 at module level and bound to their positions when a rig's model is composed.
4. ``EFFECT = Effect(...)``: its id, one line on what it is, and every role its forms read.
5. A keyword-only factory ``attach(*, ...) -> Attachment`` (or several, one per family of sites)
   that a rig calls with its own state names, units and ranges (``Span``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hil_plant.models.compose import Attachment

__all__ = ["LINEAR", "ROTARY", "Effect", "Motion"]


@dataclass(frozen=True, kw_only=True)
class Effect:
    """An effect as the registry knows it.

    ``id`` is what reports, fault scripts and benchmarks name it by (never renamed); ``description``
    the report's one line. ``roles``: every global name its forms read a position by (the rig binds
    those of its own quantities through its sites, the attachment the effect's own), checked when a
    model is composed. ``acts_on``: ``"plant"`` (forms at sites), or ``"readings"`` (applied to the
    recorded readings after the simulation, by the diagnosis: a sensor's delay, gain and offset).
    ``suspect``: whether the diagnosis may blame it (``Attachment.candidate`` of its attachments).
    """

    id: str
    description: str
    roles: tuple[str, ...] = ()
    acts_on: str = "plant"
    # False for a rig element a config switches on (a drive's cross-port reliefs): composed like
    # any effect, never a suspect of the diagnosis, nor listed where a rig lacks it
    suspect: bool = True

    def __post_init__(self) -> None:
        if self.acts_on not in ("plant", "readings"):
            raise ValueError(f"effect {self.id}: acts_on must be 'plant' or 'readings', not {self.acts_on!r}")

    def attachment(self, *, forms: Mapping[str, Callable[..., Any]], **declared: Any) -> Attachment:
        """This effect's forms at a rig's sites with its declarations (``Attachment``'s fields):
        what an effect's ``attach(...)`` returns, its roles those of this declaration."""
        declared.setdefault("candidate", self.suspect)
        return Attachment(effect_id=self.id, roles=self.roles, forms=forms, **declared)


@dataclass(frozen=True, kw_only=True)
class Motion:
    """The units of a drive's motion, and the tags its parameters' field names carry: a rotary
    drive's torque (N m) and angle (rad), a linear one's force (N) and travel (m)."""

    force: str  # unit of a force or torque
    force_tag: str  # how a field name spells it
    force_word: str  # "torque" or "force"
    speed: str
    speed_tag: str
    travel: str
    travel_tag: str  # the word and unit of a displacement in a field name
    stiffness: str
    stiffness_tag: str
    damping: str
    damping_tag: str


ROTARY = Motion(
    force="N m",
    force_tag="Nm",
    force_word="torque",
    speed="rad/s",
    speed_tag="rad_s",
    travel="rad",
    travel_tag="angle_rad",
    stiffness="N m/rad",
    stiffness_tag="Nm_rad",
    damping="N m s/rad",
    damping_tag="Nms_rad",
)

LINEAR = Motion(
    force="N",
    force_tag="N",
    force_word="force",
    speed="m/s",
    speed_tag="m_s",
    travel="m",
    travel_tag="travel_m",
    stiffness="N/m",
    stiffness_tag="N_m",
    damping="N s/m",
    damping_tag="Ns_m",
)
