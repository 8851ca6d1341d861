"""Model updating: fit a machine model to measurements of the real machine.

The NC's measuring function gives FRFs of the speed-controlled plant, the closed speed loop and
the closed position loop per axis at several poses; :func:`fit` moves chosen machine keys
(stiffnesses, masses, dampings, controller settings) until the linearised FRFs with the discrete
controllers at those poses match them, and says what the measurements determine.

Modules, one concept each: :mod:`.measurement_set` (the set file and its measurements), :mod:`.friction` (constant-speed
runs and their model), :mod:`.design` (candidate measurements for an undetermined key),
:mod:`.parameters` (the fitted keys, bounds, scaling), :mod:`.model` (the model of a
measurement), :mod:`.modal_scaling` (the flexible bodies of a changed material without a new
reduction), :mod:`.objective` (the FRF error), :mod:`.sensitivity` (the Jacobian: finite differences on the
study executors), :mod:`.matrix_sensitivity` (its columns by matrix derivatives for the keys that
enter M, D, K), :mod:`.solver` (band continuation and multi-start), :mod:`.progress` (the fit's
progress bar), :mod:`.identifiability`
(intervals, correlations, what is undetermined), :mod:`.result` (:class:`FitResult`),
:mod:`.fitted_file` (the checked ``fitted.toml``), :mod:`.report` (``report.md``),
:mod:`.synthetic` (measurements synthesised from a machine), :mod:`.run` (:func:`fit`, the fit
from the start machine to the result); its subcommand ``feeddrive fit`` is :mod:`feeddrive.cli.fit`.
"""
from .errors import FitInputError
from .friction import FrictionMeasurement
from .run import fit
from .measurement_set import Measurement, MeasurementSet, read_measurement_set, write_measurement_set
from .solver import SolverSettings

__all__ = ["fit", "FitInputError", "Measurement", "FrictionMeasurement", "MeasurementSet", "read_measurement_set", "write_measurement_set",
           "SolverSettings"]
