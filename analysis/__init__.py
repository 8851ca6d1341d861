"""feeddrive.analysis: metrics of time responses and frequency responses (numpy and scipy only).

Used by the tuner (:mod:`feeddrive.control.autotune`) and by the studies alike, so that a
stability margin, a bandwidth or a settling time means the same everywhere.
"""
