r"""Sonine polynomials and the moments <c^{2k}> of a Sonine expansion, any dimension.

Conventions: reduced speed c = v / v_T with v_T = sqrt(2T/m),
Maxwellian phi(c) = pi^{-d/2} exp(-c^2), and

    f(c) = phi(c) [1 + sum_{p>=1} a_p S_p(c^2)]                      (eq:Sonexp)

with a_0 = 1 and a_1 = 0 (definition of temperature).
"""

from __future__ import annotations

import numpy as np
from scipy.special import binom, gammaln

__all__ = [
    "sonine_polynomial",
    "sonine_polynomial_coefficients",
    "maxwell_moment",
    "moments_from_coefficients",
    "coefficients_from_moments",
    "moment_matrix",
]


def sonine_polynomial_coefficients(p: int, dim: int) -> np.ndarray:
    r"""Power-series coefficients of S_p(x) in the dimension ``dim``.

    S_p(x) = sum_{n=0}^{p} (-1)^n Gamma(p + d/2) / (Gamma(n + d/2) (p-n)! n!) x^n,

    the generalised Laguerre polynomial L_p^{(d/2-1)}(x).  For d = 3 this is
    the paper's (eq:Sondef); S_1..S_3 for general d are its (eq:Sonindef).

    Returns an array ``s`` of length p + 1 with S_p(x) = sum_n s[n] x^n.
    Valid for p >= 0 and any d >= 1.
    """
    if p < 0:
        raise ValueError(f"p must be >= 0, got {p}")
    half = 0.5 * dim
    n = np.arange(p + 1)
    log_mag = gammaln(p + half) - gammaln(n + half) - gammaln(p - n + 1) - gammaln(n + 1)
    return np.where(n % 2 == 0, 1.0, -1.0) * np.exp(log_mag)


def sonine_polynomial(p: int, x, dim: int):
    """S_p(x) of :func:`sonine_polynomial_coefficients`, vectorised over ``x``."""
    coeffs = sonine_polynomial_coefficients(p, dim)
    return np.polynomial.polynomial.polyval(np.asarray(x, dtype=float), coeffs)


def maxwell_moment(k, dim: int):
    r"""<c^{2k}> of the Maxwellian: Gamma(k + d/2) / Gamma(d/2).

    For d = 3 this equals (2k+1)!!/2^k, the prefactor of (eq:ckak).
    """
    k = np.asarray(k, dtype=float)
    half = 0.5 * dim
    return np.exp(gammaln(k + half) - gammaln(half))


def moment_matrix(kmax: int) -> np.ndarray:
    r"""Lower-triangular matrix B with B[k, p] = (-1)^p C(k, p), 0 <= p <= k <= kmax.

    It maps the coefficients (a_0 = 1, a_1, ..., a_kmax) to the reduced moments
    r_k = <c^{2k}> / <c^{2k}>_Maxwell.  B is an involution,
    B @ B = identity, so the same matrix maps the moments back.
    """
    k = np.arange(kmax + 1)[:, None]
    p = np.arange(kmax + 1)[None, :]
    sign = np.where(p % 2 == 0, 1.0, -1.0)
    return np.where(p <= k, sign * binom(k, p), 0.0)


def moments_from_coefficients(coefficients, dim: int, kmax: int | None = None) -> np.ndarray:
    r"""<c^{2k}>, k = 0..kmax, from Sonine coefficients (a_0, a_1, a_2, ...).

    <c^{2k}> = Gamma(k+d/2)/Gamma(d/2) [1 + sum_{p=1}^{k} (-1)^p C(k,p) a_p]
    (eq:ckak for d = 3; the same form in any d).

    ``coefficients`` has shape (..., K+1) and starts with a_0 (= 1); missing
    coefficients beyond K are zero.  Returns shape (..., kmax+1), kmax
    defaulting to K.  Moments are dimensionless (reduced speed c).
    """
    a = np.asarray(coefficients, dtype=float)
    K = a.shape[-1] - 1
    kmax = K if kmax is None else kmax
    if kmax > K:
        pad = [(0, 0)] * (a.ndim - 1) + [(0, kmax - K)]
        a = np.pad(a, pad)
    else:
        a = a[..., : kmax + 1]
    reduced = a @ moment_matrix(kmax).T
    return reduced * maxwell_moment(np.arange(kmax + 1), dim)


def coefficients_from_moments(moments, dim: int) -> np.ndarray:
    r"""Sonine coefficients (a_0, ..., a_K) from the moments (<c^0>, ..., <c^{2K}>).

    Inverts :func:`moments_from_coefficients`: with r_k = <c^{2k}> Gamma(d/2)/Gamma(k+d/2),
    a_k = sum_{p=0}^{k} (-1)^p C(k,p) r_p.  This is how DSMC moments (eq:ckT)
    become a_2..a_6 (eq:ckak).  ``moments`` has shape (..., K+1).
    """
    m = np.asarray(moments, dtype=float)
    K = m.shape[-1] - 1
    reduced = m / maxwell_moment(np.arange(K + 1), dim)
    return reduced @ moment_matrix(K).T
