r"""The exact steady scaled Boltzmann equation of a granular gas: a deterministic solver.

For the isotropic scaled distribution f(c), c = v / sqrt(2T/m), the homogeneous cooling state solves

    lambda (d f + c f'(c)) = I[f, f](c) = Q+(c) - nu(c) f(c),    lambda = mu_2 / d,
    Int f d^dc = 1,   <c^2> = d/2                                          (eq:fviaI, eq:mu2mup),

with nu(c) = beta1 Int d^dc2 f(c2) |c - c2| (beta1 = pi in d = 3, 2 in d = 2) and Q+ the gain.
The left-hand side is the scaling term (:mod:`.scaling`); a driven state (white noise, the
Fokker-Planck bath) replaces only that term and reuses the collision operator (:mod:`.operator`).

Why not a Sonine expansion: f ~ B exp(-b c) makes Int f^2/phi diverge, so no Galerkin method on
the Maxwellian weight converges.  Instead f = exp(-W) h(c^2) with a weight W that is Gaussian in
the core and exponential in the tail, and h a polynomial given at Chebyshev nodes (:mod:`.basis`).

- Path 1 (:func:`solve_hcs`, :mod:`.steady`): collocation of the equation at the nodes, every
  equation multiplied by exp(W(c_n)) so that the far tail is O(1); Q+ as a bilinear gain tensor;
  Newton on (h, lambda) with mass and <c^2> imposed; continuation in eps from the Maxwellian at
  eps = 1, and one refinement as the error estimate.
- Path 2 (:func:`solve_hcs_weak`, :mod:`.weak`): a Petrov-Galerkin form with other collision
  integrals and quadratures, sharing only the representation of f: the cross-check.
- Diagnostics (:mod:`.diagnostics`): a_p as moments of f, mu_2 and mu_p from the weak kernel
  (independent of the gain tensor), the tail fit.

The collision rule enters only through the normal restitution factor k (:mod:`.rule`); for
viscoelastic particles k depends on the normal impact speed and on the reduced dissipation, and
:func:`solve_transient_viscoelastic` (:mod:`.viscoelastic`) interpolates the gain tensor in it.  A
solve that does not converge, or whose refinement change exceeds the tolerance, is marked
``converged = False``; no number is returned unmarked.
"""

from sonine.theory.boltzmann.basis import Resolution, weight_exponent
from sonine.theory.boltzmann.diagnostics import cooling_rate_of, weak_collisional_moments
from sonine.theory.boltzmann.operator import CollisionOperator
from sonine.theory.boltzmann.rule import restitution_factor
from sonine.theory.boltzmann.scaling import hcs_scaling_term, laplacian_term, scaling_terms
from sonine.theory.boltzmann.solution import DEFAULT_TOLERANCE, HCSSolution
from sonine.theory.boltzmann.steady import solve_hcs
from sonine.theory.boltzmann.driven_transient import drive_pieces, kovacs_hump, solve_transient_driven
from sonine.theory.boltzmann.transient import solve_transient
from sonine.theory.boltzmann.viscoelastic import solve_transient_viscoelastic
from sonine.theory.boltzmann.weak import solve_hcs_weak, weak_resolution

__all__ = [
    "Resolution",
    "HCSSolution",
    "CollisionOperator",
    "solve_hcs",
    "solve_hcs_weak",
    "solve_transient",
    "solve_transient_driven",
    "solve_transient_viscoelastic",
    "kovacs_hump",
    "drive_pieces",
    "hcs_scaling_term",
    "laplacian_term",
    "scaling_terms",
    "weak_collisional_moments",
    "cooling_rate_of",
    "weight_exponent",
    "weak_resolution",
    "restitution_factor",
    "DEFAULT_TOLERANCE",
]
