"""Gantry grouping: a guide axis and synchronised axes with their own measuring systems.

All members are complete position-controlled axes fed from the guide axis' setpoints (the bank
gives every drive of an axis the same interpolated setpoints). Once per position cycle the
synchronism difference ``x_m(axis) - x_m(guide)`` of each synchronised axis is formed from the
positions the controllers measured (load units: m or rad) and logged; beyond ``limit`` a
:class:`~feeddrive.control.errors.SynchronismError` naming the group, the axes, the time and the
difference is raised (a real machine would stop).
"""
from __future__ import annotations

from dataclasses import dataclass

from .errors import ControlConfigError, SynchronismError, check_positive

__all__ = ["GantryPars", "GantryGroup"]


@dataclass(frozen=True)
class GantryPars:
    """One gantry group.

    Parameters
    ----------
    name : str
        Group name.
    guide : str
        Guide drive.
    synchronized : tuple of str
        Synchronised drives (at least one).
    limit : float
        Synchronism limit, load units (m or rad), > 0.
    enabled : bool
        False: log the difference but do not trip.
    """
    name: str
    guide: str
    synchronized: tuple[str, ...]
    limit: float
    enabled: bool = True

    def __post_init__(self):
        o = f"gantry group {self.name!r}"
        if not self.synchronized:
            raise ControlConfigError(o, "synchronized", "expected at least one synchronized axis")
        check_positive(o, "limit", self.limit)

    @classmethod
    def from_machine(cls, machine, name: str, enabled: bool = True) -> "GantryPars":
        g = machine.gantry[name]
        axis = machine.drives[g.guide].axis
        limit = machine.y_axis.sync_limit if axis == "Y" else machine.a_axis.sync_limit
        return cls(name, g.guide, tuple(g.synchronized), limit, enabled)


class GantryGroup:
    """Synchronism supervision of one group, indices into the bank's drive order."""

    def __init__(self, pars: GantryPars, drive_names: tuple[str, ...]):
        self.pars = pars
        for key, n in [("guide", pars.guide)] + [(f"synchronized[{i}]", s) for i, s in enumerate(pars.synchronized)]:
            if n not in drive_names:
                raise ControlConfigError(f"gantry group {pars.name!r}", key,
                                         f"unknown drive {n!r}; drives are: {', '.join(drive_names)}")
        self.guide = drive_names.index(pars.guide)
        self.members = tuple(drive_names.index(s) for s in pars.synchronized)
        self._limit = pars.limit
        self.difference = [0.0] * len(self.members)

    def reset(self) -> None:
        self.difference = [0.0] * len(self.members)

    def check(self, t: float, x_meas) -> None:
        """Form the differences from the measured positions ``x_meas`` (per drive) at time ``t``."""
        xg = x_meas[self.guide]
        diff = [x_meas[i] - xg for i in self.members]
        self.difference = diff
        if self.pars.enabled:
            lim = self._limit
            for j, d in enumerate(diff):
                if d > lim or d < -lim:
                    p = self.pars
                    raise SynchronismError(p.name, p.guide, p.synchronized[j], t, d, lim)
