"""Deprecated path of :mod:`sonine.cache`, the disk cache of exact HCS solutions."""

from sonine.stats._moved import forward

__getattr__ = forward(__name__, "sonine.cache")
