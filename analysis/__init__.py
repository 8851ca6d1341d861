"""feeddrive.analysis: what is computed from responses, numpy and scipy only.

Metrics of time and frequency responses (:mod:`.metrics`; used by the tuner,
:mod:`feeddrive.control.autotune`, and by the studies alike, so that a stability margin, a
bandwidth or a settling time means the same everywhere), the low-frequency asymptote of a
transfer function that the loop metrics are referenced to (:mod:`.asymptote`), crossings and
peaks between the lines of a frequency response (:mod:`.line_interpolation`), the phase of a frequency response
(:mod:`.phase`), mode tracking over a family of linear models (:mod:`.mode_tracking`) and the clusters of
repeated eigenvalues it follows as subspaces (:mod:`.mode_clusters`), the
excitation signals of a simulated NC measurement (:mod:`.excitation`) and the FRF estimation from
its records (:mod:`.estimation`), measured data from the real machine (:mod:`.measurements`) and
its comparison with a simulation (:mod:`.deviation`).
"""
