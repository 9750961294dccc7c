"""Deprecated path of :mod:`sonine.stats.finite_n`, the finite-N offsets of a_k and the estimate at infinite N."""

from sonine.stats._moved import forward

__getattr__ = forward(__name__, "sonine.stats.finite_n")
