"""Deprecated path of :mod:`sonine.stats.uncertainty`, the uncertainty rule of a_k (pooled replica variances)."""

from sonine.stats._moved import forward

__getattr__ = forward(__name__, "sonine.stats.uncertainty")
