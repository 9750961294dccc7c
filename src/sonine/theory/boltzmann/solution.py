r"""The result of the exact Boltzmann solver, :class:`HCSSolution`, and starts built from one."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sonine.theory.boltzmann.basis import ChebyshevBasis, Resolution, SpeedGrid, evaluate_f, weight

__all__ = ["DEFAULT_TOLERANCE", "HCSSolution", "maxwellian_start", "transferred_start"]

#: Default refinement tolerance on a_2..a_6: 1e-7 in d = 3, 1e-6 in d = 2.
DEFAULT_TOLERANCE = {3: 1e-7, 2: 1e-6}


@dataclass(frozen=True)
class HCSSolution:
    """The exact scaled steady state (the HCS, or a driven state) at one (eps, d).

    Attributes: eps, dim; c, f: the speed nodes and f there; coefficients: {p: a_p}, p = 2..10
    (moments of f); mu2 (weak kernel, psi = c^2) and lam (the eigenvalue lambda of the scaling
    term, = mu2/d up to the residual); tail_b, tail_prefactor, tail_window: fit of
    ln f = ln B - b c on the window (None where the domain holds no asymptotic tail);
    residual: max |scaled equation| of the least-squares solution; refinement_change: max
    |change of a_2..a_6| under :meth:`Resolution.refined`; converged; seconds (wall);
    resolution; weight_b, length: the weight exponent and the end of the domain.
    """

    eps: float
    dim: int
    c: np.ndarray
    f: np.ndarray
    h: np.ndarray
    coefficients: dict
    mu2: float
    lam: float
    tail_b: float | None
    tail_prefactor: float | None
    tail_window: tuple | None
    residual: float
    refinement_change: float
    converged: bool
    seconds: float
    resolution: Resolution
    weight_b: float
    length: float
    message: str = ""
    moments: dict = field(default_factory=dict)
    newton_converged: bool = True
    #: the homogeneous state (:data:`sonine.theory.states.STATES`) and its friction (fokker-planck only)
    state: str = "hcs"
    friction: float | None = None
    #: white noise: A of a fit ln f = ln B - A c^(3/2) (:func:`sonine.theory.boltzmann.diagnostics.tail_fit`);
    #: None otherwise
    tail_A: float | None = None

    def with_tolerance(self, tolerance: float) -> "HCSSolution":
        """The same solution judged against another refinement tolerance."""
        ok = bool(self.newton_converged and np.isfinite(self.refinement_change)
                  and self.refinement_change <= tolerance)
        msg = "" if ok else ("Newton did not converge" if not self.newton_converged
                             else f"refinement change {self.refinement_change:.2e} > {tolerance:.1e}")
        return replace(self, converged=ok, message=msg)

    @property
    def lambda_(self) -> float:
        """lambda = mu_2 / d."""
        return self.mu2 / self.dim

    def a(self, p: int) -> float:
        """The Sonine coefficient a_p, p = 2..10."""
        return self.coefficients[p]

    def __call__(self, c) -> np.ndarray:
        """f(c) (zero beyond the domain end)."""
        return evaluate_f(self.h, self.resolution.nodes, self.length, self.weight_b, c)

    def as_dict(self) -> dict:
        """The JSON row of ``sonine solve``: eps, dim, a2..a10, mu2, the tail fit, the residual,
        the refinement change, converged and seconds (a driven state adds state, friction, tail_A)."""
        row = {"eps": self.eps, "dim": self.dim}
        for p in range(2, 11):
            row[f"a{p}"] = self.coefficients[p]
        row.update(mu2=self.mu2, tail_b=self.tail_b, tail_prefactor=self.tail_prefactor,
                   residual=self.residual, refinement_change=self.refinement_change,
                   converged=bool(self.converged), seconds=self.seconds)
        if self.state != "hcs":  # a driven row: the same keys, plus its state (as in `sonine theory`)
            row.update(state=self.state, friction=self.friction, tail_A=self.tail_A)
        return row


def maxwellian_start(grid: SpeedGrid) -> np.ndarray:
    """h of the Maxwellian f = exp(-c^2) / pi^(d/2) at the nodes of ``grid``."""
    c = grid.basis.c
    return np.exp(weight(c, grid.b) - c * c) / math.pi ** (grid.dim / 2)


def transferred_start(sol: HCSSolution, grid: SpeedGrid) -> np.ndarray:
    """h at the nodes of ``grid`` for the f of ``sol``; beyond sol's domain, sol's end value of h along sol's W."""
    c = grid.basis.c
    cc = np.minimum(c, sol.length)
    base = ChebyshevBasis(sol.resolution.nodes, sol.length).matrix(cc * cc) @ sol.h
    return base * np.exp(weight(c, grid.b) - weight(c, sol.weight_b))
