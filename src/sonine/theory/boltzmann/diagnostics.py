r"""Diagnostics of an exact solution: its Sonine coefficients and moments, weak-form collisional
moments and the cooling rate from an independent quadrature, and the tail fit.

All of them are functions of f (or of h on a :class:`~sonine.theory.boltzmann.basis.SpeedGrid`);
none uses the solver's gain tensor, so they check it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.special import ellipe, ellipk, gammaln

from sonine._validate import ParameterError, check_dim
from sonine.theory.boltzmann import _kernels as kern
from sonine.theory.boltzmann.basis import evaluate_f, gauss_legendre, speed_pairs, sphere_surface
from sonine.theory.boltzmann.rule import restitution_factor
from sonine.theory.polynomials import sonine_polynomial
from sonine.theory.states import as_state

__all__ = ["Tail", "coefficients_and_moments", "cooling_rate_of", "tail_fit", "weak_collisional_moments"]


def coefficients_and_moments(grid, h: np.ndarray) -> tuple[dict, dict]:
    r"""({p: a_p} for p = 2..10, {p: <c^p>} for even p = 0..20) of f = exp(-W) h on ``grid``.

    a_p = p! Gamma(d/2)/Gamma(p + d/2) Int S_p(c^2) f d^dc (moments of f, not fitted);
    ``grid``: anything with ``dim`` and ``moment_vector`` (a SpeedGrid).
    """
    d = grid.dim
    coeffs, moments = {}, {}
    for p in range(2, 11):
        norm = math.exp(gammaln(p + 1) + gammaln(d / 2) - gammaln(p + d / 2))
        coeffs[p] = float(norm * (grid.moment_vector(lambda c, p=p: sonine_polynomial(p, c * c, d)) @ h))
    for p in range(0, 21, 2):
        moments[p] = float(grid.moment_vector(lambda c, p=p: c**p) @ h)
    return coeffs, moments


def weak_collisional_moments(f, eps: float, dim: int, powers=(2, 4, 6, 8), length: float = 8.0,
                             radial: int = 16, panel: float = 0.5, angular: int = 16) -> np.ndarray:
    r"""mu_p = -1/2 Omega_d Int Int F(c1) F(c2) K_{c^p}(c1, c2) dc1 dc2 for an isotropic f, F = Omega_d c^{d-1} f.

    K_psi(c1, c2) = E[Theta(u) u (psi(c1') + psi(c2') - psi(c1) - psi(c2))] is the weak-form
    kernel (mean over the directions of c1, c2 and the impact direction; u the approach speed).
    ``f``: a callable f(c) on [0, ``length``] (zero beyond), normalised as a density in d^dc.
    K_psi by the exact 1-D u-reduction in d = 3, by a 2-D angular quadrature in d = 2; the
    (c1, c2) quadrature is split at c1 = c2.  Even p only; eps in (0, 1], d = 2, 3.  This
    evaluator is independent of the gain tensor used by the solver.
    """
    d = check_dim(dim)
    pw = np.asarray(powers, dtype=float)
    if pw.ndim != 1 or np.any(pw % 2) or np.any(pw < 0) or np.any(np.diff(pw) <= 0):
        raise ParameterError("powers (moment orders p) must be ascending even integers >= 0")
    k = restitution_factor(eps)
    c1, c2, w = speed_pairs(length, radial, panel)
    om = sphere_surface(d)
    F1 = om * c1 ** (d - 1) * f(c1)
    F2 = om * c2 ** (d - 1) * f(c2)
    out = np.empty((c1.size, pw.size))
    gx, gw = gauss_legendre(max(angular, int(pw.max()) // 2 + 3) if d == 3 else angular)
    if d == 3:
        kern.weak_moment_kernel_d3(c1, c2, k, pw, gx, gw, out)
    else:
        kern.weak_kernel_values(c1, c2, k, d, 0, 0.0, pw, 0.0, gx, gw, out)
    return -0.5 * om * ((w * F1 * F2) @ out)


def _relative_speed_cubed(c1, c2, dim: int) -> np.ndarray:
    r"""<|c1 - c2|^3> over the angle between c1 and c2 (isotropic, closed form).

    d = 3: [(c1+c2)^5 - |c1-c2|^5] / (10 c1 c2), written as a sum without cancellation;
    d = 2: (2/pi) (c1+c2)^3 [2 (2-m) E(m) - (1-m) K(m)] / 3, m = 4 c1 c2 / (c1+c2)^2.
    """
    c1, c2 = np.asarray(c1, dtype=float), np.asarray(c2, dtype=float)
    x, y = c1 + c2, np.abs(c1 - c2)
    if dim == 3:
        return (x**4 + x**3 * y + x**2 * y**2 + x * y**3 + y**4) / (5.0 * np.maximum(c1, c2))
    m = np.where(x > 0, 4 * c1 * c2 / np.where(x > 0, x, 1.0) ** 2, 0.0)
    mk = np.where(m < 1.0, (1.0 - m) * ellipk(np.minimum(m, 1.0 - 1e-300)), 0.0)
    return (2.0 / np.pi) * x**3 * (2.0 * (2.0 - m) * ellipe(m) - mk) / 3.0


def cooling_rate_of(f, eps: float, dim: int, length: float, radial: int = 16, panel: float = 0.5) -> float:
    r"""mu_2 of an isotropic f from the weak form with psi = c^2, in closed form over the angles.

    A collision changes c1^2 + c2^2 by -(1 - eps^2) u^2 / 2 (u = g.e), so
    K_{c^2}(c1, c2) = -(1 - eps^2)/2 C_d <|c1 - c2|^3>, C_d = E_e[Theta(u) u^3] / |g|^3 = 1/8 (d = 3),
    2/(3 pi) (d = 2), and mu_2 = -1/2 Omega_d Int Int F(c1) F(c2) K dc1 dc2 (F = Omega_d c^{d-1} f;
    the (c1, c2) quadrature on [0, ``length``]^2 split at c1 = c2).  Independent of lambda and of
    the gain tensor.  eps in (0, 1], d = 2, 3.
    """
    d = check_dim(dim)
    c1, c2, w = speed_pairs(length, radial, panel)
    om = sphere_surface(d)
    f1 = _unique_values(f, c1)
    F1 = om * c1 ** (d - 1) * f1
    F2 = om * c2 ** (d - 1) * f(c2)
    cd = 1.0 / 8.0 if d == 3 else 2.0 / (3.0 * math.pi)
    kernel = -0.5 * (1.0 - eps * eps) * cd * _relative_speed_cubed(c1, c2, d)
    return float(-0.5 * om * np.sum(w * F1 * F2 * kernel))


def _unique_values(f, c):
    """f(c) evaluated once per distinct value of c."""
    u, inv = np.unique(c, return_inverse=True)
    return f(u)[inv]


class Tail(NamedTuple):
    """A fitted tail: ln f = ln B - b c (the cooling state) or ln f = ln B - A c^(3/2) (white noise).

    Fields that do not apply, and all of them where the domain holds no asymptotic tail, are None.
    """

    b: float | None = None
    prefactor: float | None = None
    A: float | None = None
    window: tuple | None = None


def _log_line(op, h, c_lo: float, c_hi: float, abscissa):
    """(slope, intercept) of a least-squares line ln f against abscissa(c) on 41 points of [c_lo, c_hi];
    None where f <= 0 at one of them."""
    c = np.linspace(c_lo, c_hi, 41)
    f = evaluate_f(h, op.basis.n, op.length, op.b, c)
    if np.any(f <= 0):
        return None
    return np.polyfit(abscissa(c), np.log(f), 1)


def tail_fit(op, h: np.ndarray, state=None) -> Tail:
    r"""The tail of the solution h on ``op`` (a SpeedGrid) for the homogeneous ``state``.

    The cooling state: ln f = ln B - b c (eq:tail) on [c_hi - 4, c_hi], c_hi = L - 12/b, well
    inside the domain (clear of the truncation at L); the window must start beyond
    max(b/2, 3) (where W turns exponential).  White noise: ln f = ln B - A c^(3/2) on the last
    3 units of speed where h is still above 1e-8 of its largest value (beyond, the values carry
    no relative precision); the window must start at c >= 3.  The Fokker-Planck bath has no
    such tail: nothing is fitted.
    """
    st = as_state(state)
    if st.is_hcs:
        b = op.b
        if not math.isfinite(b):
            return Tail()
        c_hi = op.length - 12.0 / b
        c_lo = c_hi - 4.0
        if c_lo < max(b / 2, 3.0):
            return Tail()
        line = _log_line(op, h, c_lo, c_hi, lambda c: c)
        if line is None:
            return Tail()
        return Tail(b=float(-line[0]), prefactor=float(math.exp(line[1])), window=(float(c_lo), float(c_hi)))
    if st.name != "white-noise":
        return Tail()
    c = np.linspace(0.0, op.length, 801)
    hv = op.basis.values(h, c * c)
    keep = np.nonzero(hv >= 1e-8 * np.max(np.abs(hv)))[0]
    c_hi = float(c[keep[-1]]) if keep.size else 0.0
    c_lo = c_hi - 3.0
    if c_lo < 3.0:
        return Tail()
    line = _log_line(op, h, c_lo, c_hi, lambda c: c**1.5)
    return Tail(A=float(-line[0]), window=(c_lo, c_hi)) if line is not None else Tail()
