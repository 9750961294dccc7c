r"""The discretised collision operator of the exact Boltzmann solver, I[f, f] = Q+ - nu f, on the nodes of h.

Q+ is the push-forward integral of :mod:`sonine.theory.boltzmann._kernels` (2-D, analytic
integrand), so exp(W) Q+(c_n) = sum_jk G[n, j, k] h_j h_k with a bilinear gain tensor G built
once per (eps, d, resolution); every equation is multiplied by exp(W(c_n)), so an equation in
the far tail is O(1).  nu is a linear functional of h: the angular mean of |c - c2| is
(3 c>^2 + c<^2)/(3 c>) in d = 3 and (2/pi)(c + c2) E(4 c c2/(c + c2)^2) in d = 2, and the
quadrature is split at c2 = c.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ellipe

from sonine.theory.boltzmann import _kernels as kern
from sonine.theory.boltzmann.basis import (
    BETA1,
    GRADE,
    Resolution,
    SpeedGrid,
    gauss_legendre,
    graded_edges,
    panel_rule,
    sphere_surface,
    weight,
)
from sonine.theory.boltzmann.rule import restitution_factor

__all__ = ["CollisionOperator"]


class CollisionOperator(SpeedGrid):
    r"""The discretised collision operator at one (eps, d, resolution), on the nodes of h.

    exp(W(c_n)) I[f, f] at c = c_n = sum_jk G[n, j, k] h_j h_k - (V h)_n h_n, with G the gain
    tensor (push-forward form) and V the collision frequency nu(c_n) = (V h)_n,
    nu(c) = beta1 Int d^dc2 f(c2) |c - c2| (beta1 = pi in d = 3, 2 in d = 2).  Moments:
    Int psi f d^dc = moment_vector(psi) @ h.  This object knows nothing of the scaling term,
    so a driven state reuses it with another left-hand side
    (:func:`sonine.theory.boltzmann.scaling.scaling_terms`).
    """

    def __init__(self, eps: float, dim: int, resolution: Resolution, b: float | None = None):
        super().__init__(eps, dim, resolution, b)
        self.k = restitution_factor(self.eps)
        self.gain = self._gain_tensor()
        self.frequency = self._frequency_matrix()

    def _marginal_matrix(self) -> np.ndarray:
        """R with r_m = exp(W(c_m)) g(c_m) = (R h)_m, g the marginal of f along e."""
        b, L, d = self.b, self.length, self.dim
        rows = []
        for cm in self.basis.c:
            if d == 3:  # g(a) = 2 pi Int_a^L c f(c) dc
                q, w = panel_rule(graded_edges(cm, L, GRADE[3:]), self.res.radial)
                vals = 2 * np.pi * w * q * np.exp(weight(cm, b) - weight(q, b))
                rows.append(vals @ self.basis.matrix(q**2))
            else:  # g(a) = 2 Int_0^sqrt(L^2-a^2) f(sqrt(a^2 + r^2)) dr
                top = math.sqrt(max(L * L - cm * cm, 0.0))
                q, w = panel_rule(graded_edges(0.0, top, GRADE[3:]), self.res.radial)
                cc = np.sqrt(cm * cm + q * q)
                vals = 2 * w * np.exp(weight(cm, b) - weight(cc, b))
                rows.append(vals @ self.basis.matrix(cc**2))
        return np.array(rows)

    def _frequency_matrix(self) -> np.ndarray:
        """V with nu(c_n) = (V h)_n, nu(c) = beta1 Omega Int c2^{d-1} f(c2) <|c - c2|> dc2."""
        b, L, d = self.b, self.length, self.dim
        pref = BETA1[d] * sphere_surface(d)
        rows = []
        for cn in self.basis.c:
            left = cn - graded_edges(0.0, cn, GRADE)[::-1]
            right = graded_edges(cn, L, GRADE)
            q, w = panel_rule(np.concatenate([left[:-1], right]), self.res.radial)
            big, small = np.maximum(q, cn), np.minimum(q, cn)
            if d == 3:
                mean = (3 * big**2 + small**2) / (3 * big)
            else:
                m = np.where(big > 0, 4 * big * small / (big + small) ** 2, 0.0)
                mean = 2 / np.pi * (big + small) * ellipe(m)
            vals = pref * w * q ** (d - 1) * np.exp(-weight(q, b)) * mean
            rows.append(vals @ self.basis.matrix(q**2))
        return np.array(rows)

    def _gain_tensor(self) -> np.ndarray:
        """G[n, j, k]: exp(W(c_n)) Q+(c_n) = sum_jk G[n, j, k] h_j h_k (push-forward form)."""
        d, res = self.dim, self.res
        gx, gw = gauss_legendre(res.radial)
        if d == 3:
            ang_edges = np.array([-1.0, -0.4, -0.1, 0.0, 0.1, 0.4, 1.0])
            ax, aw = panel_rule(ang_edges, res.angular)
            aw = aw * 2 * np.pi
        else:
            ang_edges = np.pi * np.array([0.0, 0.37, 0.47, 0.5, 0.53, 0.63, 1.0])
            ax, aw = panel_rule(ang_edges, res.angular)
            aw = aw * 2
        cap = ax.size * (kern.T_OFFSETS.size + 2) * gx.size
        c1sq, a2sq, wts = np.empty(cap), np.empty(cap), np.empty(cap)
        marg = self._marginal_matrix()
        n = self.basis.n
        gain = np.empty((n, n, n))
        for i, s in enumerate(self.basis.c):
            m = kern.gain_points(s, self.k, d, self.length, self.b, ax, aw, gx, gw,
                                 kern.T_OFFSETS, kern.PRUNE, c1sq, a2sq, wts)
            left = self.basis.matrix(c1sq[:m]) * wts[:m, None]
            right = self.basis.matrix(a2sq[:m])
            gain[i] = (left.T @ right) @ marg
        return gain

    def collision(self, h: np.ndarray) -> np.ndarray:
        """exp(W(c_n)) I[f, f] at c = c_n at the nodes."""
        return np.einsum("njk,j,k->n", self.gain, h, h) - (self.frequency @ h) * h

    def collision_jacobian(self, h: np.ndarray) -> np.ndarray:
        """d collision(h) / dh (an N x N matrix)."""
        gh = np.einsum("njk,k->nj", self.gain, h) + np.einsum("njk,j->nk", self.gain, h)
        return gh - np.diag(self.frequency @ h) - self.frequency * h[:, None]
