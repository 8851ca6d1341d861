"""feeddrive: mechatronic system simulation of machine-tool feed drives on Exudyn.

>>> import feeddrive as fd
>>> m = fd.load_machine("reference")                       # a shipped name or a machine file
>>> sim = fd.Simulation(m, pose=fd.Pose(y=0.0, a_deg=0.0), model="rigid")     # doctest: +SKIP
>>> res = sim.move(y=(0.0, 0.01), a_deg=(0.0, 3.0), feedforward="poly_exact")  # doctest: +SKIP
>>> t, e = res.following_error("Y")                                             # doctest: +SKIP

Subpackages, bottom to top (docs/layout.md)
-------------------------------------------
config          : the machine description: machine files, bounds, checks, structures, poses, the
                  lumped design model and the holding torques derived from it.
physics         : the laws of the contact elements (the friction element).
flatness        : sympy derivation of lumped models and the flatness-based exact feedforward.
analysis        : metrics of responses, excitation and FRF estimation, measured data.
control         : sampled cascade drive controllers, gantry and main-sub couplings (numpy).
mbs_models      : FEM meshes, modal reduction and the Exudyn assembly of a machine.
simulation      : the one layer that couples control and mbs_models: engines, moves, Simulation.
parameter_study : the generic parameter-study engine: spaces, executors, cached cases, reports.
studies         : the studies users run (feedforward, FRF, positioning, sweeps, tuning).
fitting         : model updating: fit machine keys to measured FRFs (``fit``), beside the studies.
cli             : the ``feeddrive`` command line.

The machine description (TOML) is read with :func:`load_machine`. ``Simulation``,
``simulate``, ``frf``, ``ParameterStudy`` and ``fit`` are imported on first use (they load Exudyn).
"""
from ._util import moved as _moved
from .config import (Machine, MachineConfigError, Pose, PoseError, dump_machine, load_machine, reference_machine_path,
                     save_machine, shipped_machines)

__version__ = "0.1.0"

_moved.install()  # the module paths of the previous layout keep importing, with a warning

#: public names imported on first use: name -> module
_LAZY = {"Simulation": "simulation.simulation", "MoveResult": "simulation.move_result",
         "simulate": "simulation.simulation", "SimulationError": "simulation.result",
         "frf": "studies.frf", "ParameterStudy": "parameter_study.study", "fit": "fitting.run"}

__all__ = ["Machine", "MachineConfigError", "load_machine", "dump_machine", "save_machine",
           "reference_machine_path", "shipped_machines", "Pose", "PoseError", *_LAZY, "__version__"]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'feeddrive' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
