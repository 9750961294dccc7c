r"""Path 2: a Petrov-Galerkin (weak) form of the steady scaled equation, a cross-check of path 1.

    -lambda Int F c psi_i' dc = 1/2 Omega_d Int Int F(c1) F(c2) K_{psi_i}(c1, c2) dc1 dc2,  F = Omega_d c^{d-1} f,

with the weak kernel K_psi(c1, c2) = E[Theta(u) u (psi(c1') + psi(c2') - psi(c1) - psi(c2))]
(psi = 1 gives 0 = 0, psi = c^2 gives lambda = mu_2/d).  It shares only the representation of
f with path 1 (:mod:`sonine.theory.boltzmann.steady`): different equations, collision integrals
and quadratures, so the two agreeing checks each discretisation.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._validate import check_dim
from sonine.theory.boltzmann import _kernels as kern
from sonine.theory.boltzmann.basis import (
    Resolution,
    SpeedGrid,
    c_weight_prime,
    gauss_legendre,
    speed_pairs,
    sphere_surface,
    weight,
)
from sonine.theory.boltzmann.diagnostics import coefficients_and_moments
from sonine.theory.boltzmann.rule import restitution_factor
from sonine.theory.boltzmann.solution import HCSSolution, maxwellian_start, transferred_start
from sonine.theory.boltzmann.steady import Constraints
from sonine.theory.polynomials import sonine_polynomial
from sonine.theory.predictions import cooling_rate

__all__ = ["WeakGalerkin", "solve_hcs_weak", "weak_resolution"]


class WeakGalerkin(SpeedGrid):
    r"""The discretised weak form at one (eps, d, resolution): residual and Jacobian in (h, lambda).

    Tests psi_i(c) = exp(theta W(c)) T_i(2 min(c^2/L^2, 1) - 1), i = 0..N-1, theta = 1/4, on the
    trial space of path 1 (h at N Chebyshev nodes in c^2); K_psi by the 2-D angular rule of
    :func:`sonine.theory.boltzmann._kernels.weak_kernel_values` in d = 2 and 3, the (c1, c2)
    quadrature split at c1 = c2.  The choices:

    - Chebyshev tests on the trial interval [0, L^2] keep the Jacobian of full rank, so the
      solution does not depend on the start (a wider interval made the Jacobian rank-deficient
      and Newton only refined its start).  Beyond L the tests are held at T_i(1) = 1; that adds
      < exp(-(1 - theta) W(L)) to an equation.
    - N tests for the N - 1 unknowns left by mass and <c^2>, solved as least squares: the span
      nearly holds psi = 1, whose equation is 0 = 0.
    - theta = 1/4 balances the two errors: the truncation of f at L seen by the tests,
      ~ exp(-(1 - theta) W(L)) (below 1e-12 at the default W(L) = 45, where theta = 1/2 leaves
      ~ 1e-8), and a tail weighed so weakly that a6 depends on the start (theta = 0).
    - K_psi is symmetric in (c1, c2), so only half the pairs are evaluated; the angular rule is
      symmetric to round-off in d = 2 and to its quadrature error in d = 3, which moves a2..a6 by
      at most ~1e-10.

    Accuracy: with :func:`weak_resolution`, a2 agrees with path 1 to ~1e-8 (d = 3: 5e-9 at eps = 0.5,
    1.2e-8 at 0.1), and a2..a6 do not depend on the start to 3e-11.
    """

    #: theta of the tests (both d)
    THETA = 0.25

    def __init__(self, eps: float, dim: int, res: Resolution):
        super().__init__(eps, dim, res)
        self.theta = self.THETA
        self.k = restitution_factor(self.eps)
        nt = self.n_tests = res.nodes
        self.lhs = self._lhs_matrix(nt)
        self.tensor = self._collision_tensor(nt)

    def _lhs_matrix(self, nt: int) -> np.ndarray:
        """A[i, j] = Int Omega c^d exp(-W) psi_i'(c) P_j(c^2) dc (P_j: h's cardinal functions)."""
        qc, qw, xt = self.qc, self.qw, self.length**2
        y = 2 * qc**2 / xt - 1
        tcheb = np.polynomial.chebyshev.chebvander(y, nt - 1)  # (q, i)
        dcheb = np.stack([np.polynomial.chebyshev.chebval(y, np.polynomial.chebyshev.chebder(np.eye(nt)[i]))
                          for i in range(nt)], axis=1) if nt > 1 else np.zeros_like(tcheb)
        ew = np.exp(self.theta * weight(qc, self.b))
        wprime = c_weight_prime(qc, self.b) / np.where(qc > 0, qc, 1.0)
        dpsi = ew[:, None] * (self.theta * wprime[:, None] * tcheb + dcheb * (4 * qc / xt)[:, None])
        om = sphere_surface(self.dim)
        return (dpsi * (om * qw * qc**self.dim * np.exp(-weight(qc, self.b)))[:, None]).T @ self.basis.matrix(qc**2)

    def _collision_tensor(self, nt: int) -> np.ndarray:
        """T[i, j, k] = 1/2 Omega Sum_pairs w K_i(c1, c2) F_j(c1) F_k(c2), on half the pairs (K is symmetric)."""
        res, d, n, xt = self.res, self.dim, self.basis.n, self.length**2
        om = sphere_surface(d)
        c1, c2, w = speed_pairs(self.length, res.radial, res.panel, half=True)
        # psi_i(s') <= exp(theta (W1 + W2)) (energy falls, W is subadditive in c^2), so a pair adds
        # at most ~exp(-(1 - theta)(W1 + W2)) to an O(1) equation: drop it below round-off
        keep = (1.0 - self.theta) * (weight(c1, self.b) + weight(c2, self.b)) <= kern.PRUNE
        c1, c2, w = c1[keep], c2[keep], w[keep]
        kv = np.empty((c1.size, nt))
        gx, gw = gauss_legendre(res.angular)
        kern.weak_kernel_values(c1, c2, self.k, d, 1, self.b, np.array([xt]), self.theta, gx, gw, kv)
        tensor = np.zeros((nt, n, n))
        starts = np.flatnonzero(np.r_[True, c1[1:] != c1[:-1]])
        ends = np.r_[starts[1:], c1.size]
        for s0, s1 in zip(starts, ends):
            a = c1[s0]
            fa = om * a ** (d - 1) * math.exp(-float(weight(a, self.b))) * self.basis.matrix([a * a])[0]
            cc = c2[s0:s1]
            fb = self.basis.matrix(cc**2) * (om * cc ** (d - 1) * np.exp(-weight(cc, self.b)) * w[s0:s1])[:, None]
            inner = kv[s0:s1].T @ fb  # (i, k)
            tensor += inner[:, None, :] * fa[None, :, None]
        return 0.5 * om * tensor

    def residual(self, h, lam):
        """The N weak equations, left minus right side."""
        return -lam * (self.lhs @ h) - np.einsum("ijk,j,k->i", self.tensor, h, h)

    def jacobian(self, h, lam):
        """d residual / d(h, lambda) (N x (N + 1))."""
        jh = -lam * self.lhs - np.einsum("ijk,k->ij", self.tensor, h) - np.einsum("ijk,j->ik", self.tensor, h)
        return np.hstack([jh, -(self.lhs @ h)[:, None]])


def weak_resolution(dim: int) -> Resolution:
    """Default discretisation of path 2: a shorter domain (W(L) = 45: f(L) ~ 3e-20) than path 1's,
    which also carries the tail fit; d = 3: 56 nodes, 14 radial and 20 angular points per panel
    (against 72 nodes, 18 + 24 points, W(L) = 50, a_2 moves by 7.7e-10 at eps = 0.1, a_2..a_6 by at
    most 7.0e-9); d = 2: 72 nodes, 12 radial and 10 angular points per panel (against 100 nodes,
    16 + 16 points, W(L) = 50, a_2 moves by 1.1e-9 at eps = 0.1 and 1.1e-11 at 0.5, a_2..a_6 by at
    most 5e-9 and 1e-9)."""
    if check_dim(dim) == 3:
        return Resolution(nodes=56, radial=14, angular=20, weight_cut=45.0)
    return Resolution(nodes=72, radial=12, angular=10, weight_cut=45.0)


def solve_hcs_weak(eps: float, dim: int = 3, resolution: Resolution | None = None,
                   start: HCSSolution | None = None, maxiter: int = 40) -> dict:
    r"""Path 2: the weak-form Petrov-Galerkin solution of the scaled HCS at one eps (:class:`WeakGalerkin`).

    Started from ``start`` (a path-1 solution or None: the Maxwellian).  Returns a dict with
    eps, dim, a2..a10 ("coefficients"), lam, the residual (max |equation|, the constraints
    exact), converged, last_change (of a2, a3 in the last step) and the resolution.  A
    cross-check of :func:`sonine.theory.boltzmann.steady.solve_hcs`, not a replacement (slower).
    The result does not depend on the start, so the agreement of the paths is not inherited:
    from the Maxwellian and from path 1's solution a2..a6 agree to 3e-11 (eps = 0.1) or better,
    d = 2 and 3, default resolution.  eps in (0, 1], d = 2, 3.
    """
    d = check_dim(dim)
    res = weak_resolution(d) if resolution is None else resolution
    gal = WeakGalerkin(eps, d, res)
    if start is None:
        h = maxwellian_start(gal)
        lam = float(cooling_rate(eps, d)) / d
    else:
        h = transferred_start(start, gal)
        lam = start.lam
    # Newton steps in h itself: the tail's directions are then not near-null, and the solution
    # does not depend on the start
    cons = Constraints.normalisation(gal)
    a_rows = np.array([gal.moment_vector(lambda x, p=p: sonine_polynomial(p, x * x, d)) for p in range(2, 4)])
    prev = a_rows @ h
    moved = math.inf
    for _ in range(maxiter):
        step = cons.step(gal.jacobian(h, lam), gal.residual(h, lam), np.concatenate([h, [lam]]))
        h, lam = h + step[:-1], lam + step[-1]
        if not np.all(np.isfinite(h)):
            break
        now = a_rows @ h
        moved, prev = float(np.max(np.abs(now - prev))), now
        if moved < 1e-13:
            break
    final = float(np.max(np.abs(gal.residual(h, lam))))
    ok = bool(np.all(np.isfinite(h)) and final < 1e-10 and moved < 1e-8)
    coeffs, _moments = coefficients_and_moments(gal, h)
    return {"eps": float(eps), "dim": d, "coefficients": coeffs, "lam": float(lam),
            "residual": final, "converged": ok, "last_change": moved, "resolution": res}
