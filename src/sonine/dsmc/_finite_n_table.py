"""Deprecated path of :mod:`sonine.stats._finite_n_table`, the measured table of the finite-N offsets B_k."""

from sonine.stats._moved import forward

__getattr__ = forward(__name__, "sonine.stats._finite_n_table")
