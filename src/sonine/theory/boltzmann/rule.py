r"""The collision rule of the exact Boltzmann solver: the normal restitution factor k.

A collision changes only the normal components a_i = c_i.e of the pair:
a1' = a1 + k u, a2' = a2 - k u, u = a2 - a1, with k = (1 + eps)/2 for a constant
normal restitution eps.  Every kernel of the solver takes k as an argument and the
solver derives it here, once per restitution, so that another collision model needs
only another k.
"""

from __future__ import annotations

__all__ = ["restitution_factor"]


def restitution_factor(restitution: float) -> float:
    """k = (1 + eps)/2, the share of the normal relative velocity u that a collision transfers.

    eps in (0, 1] gives k in (1/2, 1]; k = 1 (eps = 1) exchanges the normal components.
    """
    return 0.5 * (1.0 + float(restitution))
