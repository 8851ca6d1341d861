"""feeddrive.simulation: the one layer that couples the controllers with the mechanics.

:mod:`feeddrive.control` (sampled controllers, numpy) and :mod:`feeddrive.mbs_models` (the
Exudyn machine) never import each other; this package runs a controller bank on a machine
model through an *engine*.
"""
