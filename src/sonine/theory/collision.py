r"""Exact collisional moments mu_p of a truncated Sonine expansion, d = 2 and 3.

The moments of the dimensionless collision integral (eq:def:mu2) are, by
(eq:mupviaDelta),

    mu_p = -1/2 Int dc1 dc2 de  Theta(-c12.e) |c12.e| f(c1) f(c2) Delta(c1^p + c2^p),

with the collision rule (eq:eps) and ``de`` over the whole unit sphere (circle
for d = 2).  For f = phi [1 + sum_k a_k S_k(c^2)] truncated after k0 they are
quadratic forms in the coefficients (a_0 = 1, a_1 = 0):

    mu_p = K_d sum_{k,l=0}^{k0} a_k a_l M_p(k, l),
    K_d  = pi^{d/2} / (sqrt(2 pi) Gamma(d/2))       (sqrt(2 pi) for d = 3, sqrt(pi/2) for d = 2),

the prefactor of (eq:mu4lin).  Each M_p(k, l) is a polynomial of degree <= p
in eps with rational coefficients.  In this normalisation the paper's
coefficients (eq:mu4lin, eq:T2) are

    mu_2: (1 - eps^2)(1 + 3 a2/16 + a3/64) = M_2(0,0) + 2 a2 M_2(0,2) + 2 a3 M_2(0,3),
    T1 = M_4(0,0),  T2 = 2 M_4(0,2),  T3 = 2 M_4(0,3),
    D1 = M_6(0,0),  D2 = 2 M_6(0,2),  D3 = 2 M_6(0,3).

Method (exact for polynomial x Gaussian integrands, no sampling).  Fix e along
the z axis (the integrand is rotation invariant; the integral over e gives the
sphere's surface |S^{d-1}| = 2 pi^{d/2}/Gamma(d/2)).  Under phi(c1)phi(c2) the
velocities are independent N(0, I/2).  A collision changes only the z
components; with Z = (c1z + c2z)/2 ~ N(0, 1/4) and G = c1z - c2z ~ N(0, 1) it
maps G -> -eps G, so

    c1^2  = rho1 + (Z + G/2)^2,   c1'^2 = rho1 + (Z - eps G/2)^2,
    c2^2  = rho2 + (Z - G/2)^2,   c2'^2 = rho2 + (Z + eps G/2)^2,

where rho_i = |c_i,perp|^2 ~ Gamma((d-1)/2, 1) are independent of (Z, G).  The
map (Z, G) -> (-Z, -G) leaves the integrand invariant, which turns the
half-space Theta|G| into a Laguerre weight in u = G^2/2 and gives

    M_p(k, l) = - E[ S_k(c1^2) S_l(c2^2) (c1'^p + c2'^p - c1^p - c2^p) ]

with Z ~ N(0, 1/4), u ~ Exp(1) (G = sqrt(2u)), rho1, rho2 ~ Gamma((d-1)/2).
The expectation is taken by a tensor product of Gauss-Hermite (Z),
Gauss-Laguerre (u) and generalised Gauss-Laguerre (rho, alpha = (d-3)/2)
rules with enough nodes to be exact for the polynomial degree involved; the
rho integrals are done first, so the cost is tiny.  All M_p(k, l) with
p <= 20, k, l <= 10 are tabulated once per dimension (about 0.25 s, cached)
at 21 Chebyshev nodes in eps in [0, 1], which represents these degree-<=20
polynomials exactly, and are then evaluated for any eps by Clenshaw's rule.

Accuracy: the integrand cancels strongly for large k, l (by up to ~1e6 at
k = l = 10), so the nodes are polished and the tabulation is summed in
extended precision (``numpy.longdouble``: 80-bit on x86-64 Linux).  Against
exact rational arithmetic the worst entries (p = 20, k = l = 10) agree to
2e-13 relative and typical ones to 1e-15 (tests/unit/test_collision.py).  On
platforms whose long double is plain double the worst entries lose about
three more digits.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.special import gamma, roots_genlaguerre, roots_hermite

from sonine._validate import ParameterError, check_dim

__all__ = [
    "KMAX",
    "collision_prefactor",
    "collision_matrix",
    "collision_matrices",
    "collisional_moment",
    "collisional_moment_jacobian",
    "full_coefficients",
]

#: Largest truncation order supported (k0 <= KMAX, p <= 2 KMAX is the tested range).
KMAX = 10
_PMAX = 2 * KMAX


def collision_prefactor(dim: int) -> float:
    r"""K_d = pi^{d/2} / (sqrt(2 pi) Gamma(d/2)), the prefactor of (eq:mu4lin).

    sqrt(2 pi) for d = 3 and sqrt(pi/2) for d = 2 (with de over the whole sphere).
    """
    d = check_dim(dim)
    return float(np.pi ** (d / 2) / (np.sqrt(2 * np.pi) * gamma(d / 2)))


_WIDE = np.longdouble  # tabulation precision (80-bit extended on x86-64; float64 where unavailable)


def _sonine_table(x: np.ndarray, kmax: int, dim: int) -> np.ndarray:
    """S_0..S_kmax at ``x`` (any shape) by the Laguerre three-term recurrence; shape x.shape + (kmax+1,)."""
    alpha = _WIDE(dim) / 2 - 1
    out = np.empty(x.shape + (kmax + 1,), dtype=x.dtype)
    out[..., 0] = 1
    if kmax >= 1:
        out[..., 1] = 1 + alpha - x
    for n in range(1, kmax):
        out[..., n + 1] = ((2 * n + 1 + alpha - x) * out[..., n] - (n + alpha) * out[..., n - 1]) / (n + 1)
    return out


def _gauss_rule(n: int, family: str, alpha: float = 0.0):
    """n-point Gauss rule for a probability weight, nodes and weights in extended precision.

    ``family`` "hermite": weight exp(-t^2)/sqrt(pi) on the real line; "laguerre":
    x^alpha exp(-x)/Gamma(alpha+1) on (0, inf).  scipy's float64 roots are polished by
    Newton steps on the orthonormal three-term recurrence evaluated in ``_WIDE``; the
    weights are the Christoffel numbers 1 / sum_j p_j(x_i)^2.
    """
    j = np.arange(n + 1, dtype=_WIDE)
    al = _WIDE(alpha)
    if family == "hermite":
        x0 = roots_hermite(n)[0]
        diag, off = np.zeros(n + 1, dtype=_WIDE), np.sqrt(j / 2)
    else:
        x0 = roots_genlaguerre(n, alpha)[0]
        diag, off = 2 * j + al + 1, np.sqrt(j * (j + al))
    x = x0.astype(_WIDE)

    def recurrence(x):
        p_prev, p = np.zeros_like(x), np.ones_like(x)
        dp_prev, dp = np.zeros_like(x), np.zeros_like(x)
        squares = np.ones_like(x)
        for k in range(n):
            p_next = ((x - diag[k]) * p - off[k] * p_prev) / off[k + 1]
            dp_next = ((x - diag[k]) * dp + p - off[k] * dp_prev) / off[k + 1]
            p_prev, p, dp_prev, dp = p, p_next, dp, dp_next
            if k < n - 1:
                squares += p * p
        return p, dp, squares

    for _ in range(3):
        p, dp, _sq = recurrence(x)
        x = x - p / dp
    _p, _dp, squares = recurrence(x)
    return x, 1 / squares


def _nodes(kmax: int, mmax: int, dim: int):
    """Quadrature rules exact for the degree needed by M_{2m}(k, l), k, l <= kmax, m <= mmax."""
    degree = 4 * kmax + 2 * mmax  # total degree of the integrand in (Z, G)
    t, wz = _gauss_rule(degree // 2 + 1, "hermite")
    z = t / np.sqrt(_WIDE(2))  # Z ~ N(0, 1/4)
    u, wu = _gauss_rule(degree // 4 + 1, "laguerre")  # u = G^2/2 ~ Exp(1)
    rho, wr = _gauss_rule((kmax + mmax) // 2 + 1, "laguerre", 0.5 * (dim - 3))  # Gamma((d-1)/2)
    return z, wz, u, wu, rho, wr


def _rho_average(x: np.ndarray, y: np.ndarray | None, kmax: int, mmax: int, dim: int, rho, wr) -> np.ndarray:
    """E_rho[S_k(rho + x) (rho + y)^m] for k <= kmax, m <= mmax (m = 0 only when y is None)."""
    s = _sonine_table(x[:, None] + rho[None, :], kmax, dim)  # (n, r, k)
    if y is None:
        return np.einsum("r,nrk->nk", wr, s)
    base = y[:, None] + rho[None, :]
    powers = np.empty(base.shape + (mmax + 1,), dtype=base.dtype)  # (n, r, m)
    powers[..., 0] = 1
    for m in range(mmax):
        powers[..., m + 1] = powers[..., m] * base
    return np.matmul(np.swapaxes(s * wr[:, None], 1, 2), powers)


def _tabulate(eps: np.ndarray, kmax: int, mmax: int, dim: int) -> np.ndarray:
    """M_{2m}(k, l) at the given eps values by exact quadrature; shape (len(eps), mmax+1, kmax+1, kmax+1)."""
    z, wz, u, wu, rho, wr = _nodes(kmax, mmax, dim)
    Z = np.repeat(z, u.size)
    G = np.tile(np.sqrt(2 * u), z.size)
    w = np.repeat(wz, u.size) * np.tile(wu, z.size)
    x1 = (Z + G / 2) ** 2
    x2 = (Z - G / 2) ** 2
    a2 = _rho_average(x2, None, kmax, mmax, dim, rho, wr)  # (n, l)
    b_pre = _rho_average(x1, x1, kmax, mmax, dim, rho, wr)  # (n, k, m)
    out = np.empty((eps.size, mmax + 1, kmax + 1, kmax + 1), dtype=_WIDE)
    for i, e in enumerate(eps):
        y1 = (Z - e * G / 2) ** 2
        b_post = _rho_average(x1, y1, kmax, mmax, dim, rho, wr)
        # particle 1's change; particle 2's is the transpose (swap 1 <-> 2 is (Z, G) -> (Z, -G)).
        t = np.tensordot(b_post - b_pre, a2 * w[:, None], axes=(0, 0)).transpose(1, 0, 2)  # (m, k, l)
        out[i] = -(t + np.swapaxes(t, 1, 2))
    return out


@lru_cache(maxsize=4)
def _chebyshev_table(dim: int) -> np.ndarray:
    """Chebyshev coefficients in t = 2 eps - 1 of every M_{2m}(k, l), m, k, l <= KMAX.

    Shape (2 KMAX + 1, KMAX + 1, KMAX + 1, KMAX + 1).  M_{2m} has degree 2m in eps,
    so 2 KMAX + 1 Chebyshev nodes represent all of them exactly; a smaller
    truncation is a sub-block (M_p(k, l) does not depend on it).
    """
    kmax = mmax = KMAX
    n = 2 * mmax + 1
    theta = np.pi * (np.arange(n, dtype=_WIDE) + _WIDE(0.5)) / n
    t = np.cos(theta)
    values = _tabulate((t + 1) / 2, kmax, mmax, dim)
    # discrete Chebyshev transform, exact for degree < n at the Chebyshev nodes
    basis = np.cos(np.outer(np.arange(n), theta)) * (_WIDE(2) / n)  # (j, i)
    basis[0] /= 2
    coeffs = np.tensordot(basis, values, axes=(1, 0)).astype(float)
    # Exact structure: M_{2m} has degree 2m in eps; drop round-off in the higher coefficients.
    for m in range(mmax + 1):
        coeffs[2 * m + 1 :, m] = 0.0
    coeffs.setflags(write=False)
    return coeffs


def _check_orders(kmax, mmax) -> tuple[int, int]:
    if int(kmax) != kmax or not 0 <= kmax <= KMAX:
        raise ParameterError(f"kmax (truncation order) must be an integer in [0, {KMAX}], got {kmax!r}")
    if int(mmax) != mmax or not 0 <= mmax <= _PMAX // 2:
        raise ParameterError(f"p (moment order) must be an even integer in [0, {_PMAX}], got {2 * mmax!r}")
    return int(kmax), int(mmax)


def _as_eps(eps) -> np.ndarray:
    e = np.asarray(eps, dtype=float)
    if not np.all(np.isfinite(e)) or np.any(e < 0.0) or np.any(e > 1.0):
        raise ParameterError("eps (restitution) must lie in [0, 1]")
    return e


def collision_matrices(pmax: int, kmax: int, dim: int, eps) -> np.ndarray:
    r"""All M_p(k, l) for p = 0, 2, ..., pmax and k, l = 0..kmax, vectorised over ``eps``.

    Returns shape eps.shape + (pmax//2 + 1, kmax + 1, kmax + 1); index [..., m, k, l]
    is M_{2m}(k, l) of (eq:mupviaDelta) in the normalisation mu_p = K_d a.M_p.a
    (see the module docstring).  Symmetric in (k, l); M_0 = 0 (number conservation).
    Valid for eps in [0, 1], dim 2 or 3, kmax <= 10, pmax <= 20 even.
    """
    d = check_dim(dim)
    if int(pmax) != pmax or pmax % 2:
        raise ParameterError(f"p (moment order) must be an even integer in [0, {_PMAX}], got {pmax!r}")
    kmax, mmax = _check_orders(kmax, pmax // 2)
    e = _as_eps(eps)
    coeffs = _chebyshev_table(d)[: 2 * mmax + 1, : mmax + 1, : kmax + 1, : kmax + 1]
    values = np.polynomial.chebyshev.chebval(2.0 * e - 1.0, coeffs, tensor=True)  # (m, k, l) + e.shape
    return np.moveaxis(values, (0, 1, 2), (e.ndim, e.ndim + 1, e.ndim + 2))


def collision_matrix(p: int, kmax: int, dim: int, eps) -> np.ndarray:
    r"""M_p(k, l), k, l = 0..kmax, of mu_p = K_d sum_{k,l} a_k a_l M_p(k, l)  (eq:mupviaDelta).

    ``p`` even, 0 <= p <= 20; shape eps.shape + (kmax+1, kmax+1), exact to round-off.
    For example M_2(0, 0) = 1 - eps^2, M_4(0, 0) = T1 = (1 - eps^2)(d + 3/2 + eps^2) (eq:T2).
    """
    if int(p) != p or p % 2 or not 0 <= p <= _PMAX:
        raise ParameterError(f"p (moment order) must be an even integer in [0, {_PMAX}], got {p!r}")
    return collision_matrices(int(p), kmax, dim, eps)[..., int(p) // 2, :, :]


def full_coefficients(coefficients) -> np.ndarray:
    """Normalise a coefficient vector to (a_0 = 1, a_1 = 0, a_2, ..., a_k0).

    ``coefficients`` are given as (a_2, ..., a_k0) with shape (..., k0 - 1).
    """
    a = np.asarray(coefficients, dtype=float)
    if a.ndim == 0:
        a = a[None]
    head = np.zeros(a.shape[:-1] + (2,))
    head[..., 0] = 1.0
    return np.concatenate([head, a], axis=-1)


def collisional_moment(p: int, coefficients, eps, dim: int) -> np.ndarray:
    r"""mu_p = K_d sum_{k,l} a_k a_l M_p(k, l) for f = phi [1 + sum_{k=2}^{k0} a_k S_k(c^2)]  (eq:mupviaDelta).

    ``coefficients`` = (a_2, ..., a_k0), shape (..., k0 - 1) broadcasting against ``eps``
    (a_0 = 1 and a_1 = 0 are implied).  The full quadratic form, no linearisation.
    mu_2 is the reduced cooling rate (eq:dTdt).  Dimensionless (reduced speed c).
    """
    a = full_coefficients(coefficients)
    kmax = a.shape[-1] - 1
    m = collision_matrix(p, kmax, dim, eps)
    return collision_prefactor(dim) * np.einsum("...k,...kl,...l->...", a, m, a)


def collisional_moment_jacobian(p: int, coefficients, eps, dim: int) -> np.ndarray:
    r"""d mu_p / d a_j for j = 2..k0: 2 K_d (M_p a)_j; shape (..., k0 - 1)."""
    a = full_coefficients(coefficients)
    kmax = a.shape[-1] - 1
    m = collision_matrix(p, kmax, dim, eps)
    return 2.0 * collision_prefactor(dim) * np.einsum("...kl,...l->...k", m, a)[..., 2:]
