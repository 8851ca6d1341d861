"""The machine at rest at a pose as an engine starts from it (:func:`rest_model`).

The ``exudyn`` and ``lti`` engines start from the Exudyn model built and brought to rest at the
pose (:func:`feeddrive.mbs_models.assembly.build_machine`: static equilibrium, the direct
measuring systems reading the pose, the holding torques of that equilibrium). The ``fast``
engine runs its own identified mechanics and starts from *its* rest at the pose
(:meth:`feeddrive.simulation.fast.engine.FastMachine.start_state`): the equilibrium and holding
torques of the identification, evaluated at the pose in microseconds. :class:`FastRestModel`
carries that rest with what the runs read of a model at rest (machine, pose, kind, dead-band
setting, drives, holding torques, the A axis centre), so a fast run needs no Exudyn model of its
own pose: the controllers start from exactly the torques the engine holds the machine with, and
a study over many start poses builds the identified machine once per worker
(:func:`feeddrive.simulation.engines.fast_machine`) instead of an Exudyn model per pose.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config.pose import Pose

__all__ = ["FastRestModel", "rest_model"]


@dataclass(frozen=True, eq=False)
class FastRestModel:
    """The flexible machine at rest at ``pose`` in the fast engine's identified mechanics.

    Attributes
    ----------
    machine : feeddrive.Machine
    pose : Pose
    backlash : bool
        Gear dead bands in the runs (as :func:`~feeddrive.mbs_models.assembly.build_machine`'s
        ``backlash``).
    fast : feeddrive.simulation.fast.engine.FastMachine
        The identified machine the runs use.
    drives : dict
        Drive name -> :class:`~feeddrive.simulation.fast.engine.FastDrive` (``axis``, ``side``),
        in the order of :attr:`holding_torques`.
    holding_torques : ndarray
        Motor torques that hold the rest, N m motor side.
    rest_axis_centre : ndarray (2,)
        Global (y, z) of the A axis at rest, m.
    """

    machine: object
    pose: Pose
    backlash: bool
    fast: object
    drives: dict
    holding_torques: np.ndarray
    rest_axis_centre: np.ndarray
    #: the model kind the fast engine runs
    model = "flexible"

    @property
    def drive_names(self) -> tuple:
        return tuple(self.drives)


def rest_model(machine, pose: Pose, *, model: str, engine: str, backlash: bool = True, fast_settings=None):
    """The machine at rest at ``pose`` as ``engine`` starts from it (module docstring).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
    model : {"rigid", "flexible"}
        The model kind (the fast engine runs the flexible one).
    engine : str
        :data:`feeddrive.simulation.engines.ENGINES`.
    backlash : bool
        Gear dead bands.
    fast_settings : mapping, optional
        The fast engine's settings (:class:`~feeddrive.simulation.fast.settings.FastSettings`).

    Returns
    -------
    FastRestModel for ``engine="fast"``, else the Exudyn
    :class:`~feeddrive.mbs_models.machine_model.MachineModel` at rest.
    """
    from .engines import EngineError, check_engine, fast_machine_for

    check_engine(engine)
    if engine != "fast":
        from ..mbs_models.assembly import build_machine

        return build_machine(machine, pose, model=model, backlash=backlash)
    if model != "flexible":
        raise EngineError(f"engine 'fast' runs the flexible machine; the model is {model!r} "
                          "(use model='flexible', or engine 'exudyn' for the rigid machine)")
    machine.check_pose(pose, "start pose")
    fm = fast_machine_for(machine, pose, fast_settings)
    start = fm.start_model(pose)
    return FastRestModel(machine, pose, bool(backlash), fm, dict(start.drives),
                         np.asarray(start.holding_torques, float).copy(), np.asarray(fm.axis_centre(pose), float))
