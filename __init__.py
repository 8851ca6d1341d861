"""feeddrive: mechatronic system simulation of machine-tool feed drives on Exudyn.

Subpackages
-----------
mbs_models : FEM meshes, modal reduction and the Exudyn assembly of a machine.
control    : sampled cascade drive controllers, gantry and main-sub couplings.
flatness   : sympy derivation of lumped models and the flatness-based exact feedforward.
studies    : the studies users run (moves, FRFs, sweeps, parameter studies) and the CLI.

The machine description (TOML) is read with :func:`load_machine`.
"""
from .machine import Machine, MachineConfigError, load_machine, dump_machine, save_machine, reference_machine_path

__version__ = "0.1.0"

__all__ = ["Machine", "MachineConfigError", "load_machine", "dump_machine", "save_machine",
           "reference_machine_path", "__version__"]
