"""Shared test fixtures."""

import os

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")

# Fixed seeds everywhere: Hypothesis draws its examples from a fixed stream and keeps
# no example database, so a run in CI tries exactly the examples a run here tried.
settings.register_profile("sonine", derandomize=True, database=None)
settings.load_profile("sonine")
