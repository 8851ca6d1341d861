"""Shared pytest set-up: a non-interactive matplotlib backend; Exudyn's renderer is never started."""
import os

os.environ.setdefault("MPLBACKEND", "Agg")
