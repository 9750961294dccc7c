"""Deprecated path of :mod:`sonine.stats.estimators`, the estimators (moments to a_k, batch means, tau_int, histogram edges)."""

from sonine.stats._moved import forward

__getattr__ = forward(__name__, "sonine.stats.estimators")
