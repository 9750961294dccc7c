r"""The Sonine theories in time: free cooling of the homogeneous cooling state from any a2, a3.

Time axes (unit masses, v_T = sqrt(2T), nu0 = n sigma^(d-1) v_T):

* tau, the collision-integral time of the scaled equation, d tau = nu0(T) dt;
* s, collisions per particle, ds/dtau = omega/nu0, what a DSMC run counts;
* t, physical time in units of the initial Maxwellian mean free time 1/omega_M(T0),
  omega_M(T) = 2 K_d nu0(T), K_d = pi^{d/2}/(sqrt(2 pi) Gamma(d/2)).

The scaled moments <c^p> of any f obey exactly

    d ln T / d tau = -(2/d) mu_2,                                              (eq:dTdt)
    d <c^p> / d tau = -mu_p + (p/d) mu_2 <c^p>,        p = 4, 6, ..., 2 k0,

and with <c^{2m}> = sum_j L[m, j] a_j (eq:ckak) the p = 4 and p = 6 rows read

    da2/dtau = (4/d)(1 + a2) mu_2 - 4 mu_4 / [d(d+2)],
    d(3 a2 - a3)/dtau = [-mu_6 + (6/d) <c^6> mu_2] / M_3,     M_k = Gamma(k + d/2)/Gamma(d/2).

Their fixed points are the steady hierarchy (eq:mu2mup).  The truncation enters only through the
closure mu_p(a_2, ..., a_k0): the quadratic forms mu_p = K_d a.M_p.a of
:mod:`sonine.theory.collision` (eq:mupviaDelta), evaluated by the hierarchy's own system
(:mod:`sonine.theory.hierarchy`), either in full (``linearised=False``: the fixed point is the
non-linear theory, :func:`sonine.theory.predictions.a2_nonlinear` at k0 = 2,
:func:`~sonine.theory.predictions.a2_a3_nonlinear` at k0 = 3) or with every product of two a_k dropped
in mu_p and in mu_2 <c^p> (``linearised=True``: van Noije & Ernst's a2 at k0 = 2, the linear
a2-a3 theory (eq:a3lin) at k0 = 3).

The collision frequency per particle, omega = nu0 Int Theta |c12.e| f f, is the quadratic form

    omega / omega_M = sum_{k,l} a_k a_l W(k, l) = 1 - a2/16 - a3/64 - 15 a2^2/1024 + ...   (d = 2, 3)

with W(0, k) = 2^{-k} Gamma(h + 1/2)^{-1} sum_n (-1)^n Gamma(k+h) Gamma(n+h+1/2) / [Gamma(n+h) (k-n)! n!],
h = d/2 (2 W(0, 2) = -1/16 and 2 W(0, 3) = -1/64 in d = 2 and 3), and W(k, l) from a Gaussian quadrature
exact for its polynomial integrand.  It follows the closure: linear in the a_k with ``linearised=True``,
the full quadratic form otherwise.  Only the cooling state (no thermostat) is integrated here.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import gammaln, roots_genlaguerre, roots_hermite

from sonine._validate import ParameterError, check_dim, check_restitution, check_times
from sonine.theory.collision import KMAX, _sonine_table, collision_prefactor
from sonine.theory.hierarchy import _System, moment_rows

__all__ = [
    "collision_frequency_matrix",
    "evolve_sonine",
    "initial_slopes",
    "relaxation_rate",
]

_ORDERS = {"a2": 2, "a2a3": 3}


def _order(order) -> int:
    if isinstance(order, str):
        if order in _ORDERS:
            return _ORDERS[order]
        raise ParameterError(f"order must be 'a2', 'a2a3' or an integer k0 in [2, {KMAX}], got {order!r}")
    try:
        k0 = int(order)
    except (TypeError, ValueError):
        k0 = None
    if k0 is None or k0 != order or not 2 <= k0 <= KMAX:
        raise ParameterError(f"order must be 'a2', 'a2a3' or an integer k0 in [2, {KMAX}], got {order!r}")
    return k0


@lru_cache(maxsize=None)
def collision_frequency_matrix(order: int, dim: int) -> np.ndarray:
    r"""W(k, l), k, l = 0..order, of omega/omega_M = sum_{k,l} a_k a_l W(k, l) (a_0 = 1, a_1 = 0).

    omega = nu0 Int dc1 dc2 de Theta(-c12.e) |c12.e| f(c1) f(c2) is the collision frequency per
    particle; omega_M = 2 K_d nu0 its Maxwellian value.  With C = (c1 + c2)/2 ~ N(0, I/4) and
    u = c12^2/2, weighted by |c12| (u ~ Gamma(d/2 + 1/2)): c1^2 = |C|^2 + C.c12 + u/2,
    c2^2 = |C|^2 - C.c12 + u/2, and W(k, l) = E[S_k(c1^2) S_l(c2^2)], taken by Gauss-Hermite (C
    along c12) and generalised Gauss-Laguerre rules (u; |C_perp|^2) exact for this polynomial.
    W(0, 0) = 1, 2 W(0, 2) = -1/16, 2 W(0, 3) = -1/64, W(2, 2) = -15/1024 in d = 2 and 3.  Cached per
    (order, dim); ``order`` as in :func:`evolve_sonine`.
    """
    d = check_dim(dim)
    k0 = _order(order)
    n = k0 + 2
    z, wz = roots_hermite(2 * n)  # C_z = z / sqrt(2): C_z ~ N(0, 1/4)
    u, wu = roots_genlaguerre(n, d / 2 - 0.5)
    cz = z / np.sqrt(2.0)
    wz, wu = wz / wz.sum(), wu / wu.sum()
    r, wr = roots_genlaguerre(n, (d - 3) / 2)  # |C_perp|^2 = r/2, r ~ Gamma((d-1)/2)
    rho = r / 2.0
    wr = wr / wr.sum()
    rho_, cz_, u_ = np.meshgrid(rho, cz, u, indexing="ij")
    weight = wr[:, None, None] * wz[None, :, None] * wu[None, None, :]
    cross = cz_ * np.sqrt(2.0 * u_)
    base = rho_ + cz_**2 + u_ / 2
    s1 = _sonine_table(base + cross, k0, d)
    s2 = _sonine_table(base - cross, k0, d)
    w = np.einsum("abc,abck,abcl->kl", weight, s1, s2)
    w = 0.5 * (w + w.T)
    return w


def initial_slopes(eps, dim: int = 3) -> dict:
    r"""The exact slopes in s at a Maxwellian (any eps, d), of every Sonine theory and of the exact f:

        -d lnT/ds = (1 - eps^2)/d,
        da2/ds = (1 - eps^2)(1 - 2 eps^2) / [d(d+2)],
        da3/ds = 3 (1 - eps^2)(8 eps^4 - 12 eps^2 + 3) / [4 d(d+2)(d+4)].

    (At a = 0 the collisional moments are M_p(0, 0) exactly and omega = omega_M.)  d = 3,
    eps = 0.5: 0.25, 0.025, 0.002679.  Returns {"cooling_rate", "a2", "a3"}; 0 <= eps <= 1.
    """
    d = check_dim(dim)
    e2 = np.asarray(eps, dtype=float) ** 2
    return {
        "cooling_rate": (1 - e2) / d,
        "a2": (1 - e2) * (1 - 2 * e2) / (d * (d + 2)),
        "a3": 3 * (1 - e2) * (8 * e2**2 - 12 * e2 + 3) / (4 * d * (d + 2) * (d + 4)),
    }


def relaxation_rate(eps, dim: int = 3):
    r"""Rate lambda_s of the linear a2 theory, da2/ds = -lambda_s (a2 - a2_vNE), per collision per particle:

        lambda_s = (1 + eps) [9 + 24 d - (41 - 8 d) eps + 30 eps^2 (1 - eps)] / [16 d (d+2)],

    4(d-1)/[d(d+2)] at eps = 1.  It is the linearised p = 4 row with omega = omega_M
    (``evolve_sonine(order="a2", linearised=True)`` near its fixed point, to first order).  0 <= eps <= 1.
    """
    d = check_dim(dim)
    e = np.asarray(eps, dtype=float)
    return (1 + e) * (9 + 24 * d - (41 - 8 * d) * e + 30 * e**2 * (1 - e)) / (16 * d * (d + 2))


class _Rates:
    """d/ds of (lnT, a_2..a_k0, tau, t) for the order-k0 closure (see the module docstring)."""

    def __init__(self, eps: float, dim: int, order: int, linearised: bool):
        self.dim, self.order, self.linearised = dim, order, linearised
        self.kd = collision_prefactor(dim)
        self.system = _System.build(eps, dim, order)
        self.m2 = self.system.mats[1]
        self.w = collision_frequency_matrix(order, dim)
        self.rows = moment_rows(order, dim)[2:, 2:]
        self.lin = self.system.linear() if linearised else None

    def _full(self, a: np.ndarray) -> np.ndarray:
        full = np.zeros(self.order + 1)
        full[0] = 1.0
        full[2:] = a
        return full

    def mu2_omega(self, a: np.ndarray) -> tuple[float, float]:
        """mu_2 / K_d and omega / omega_M of the closure at a = (a_2..a_k0)."""
        if self.linearised:
            return self.m2[0, 0] + 2 * self.m2[0, 2:] @ a, 1.0 + 2 * self.w[0, 2:] @ a
        full = self._full(a)
        return full @ self.m2 @ full, full @ self.w @ full

    def __call__(self, _s: float, y: np.ndarray) -> np.ndarray:
        ln_t, a = y[0], y[1:self.order]
        m2, w = self.mu2_omega(a)
        if self.linearised:
            jac, r0 = self.lin
            residual = r0 + jac @ a
        else:
            residual = self.system.residual(a)
        # d<c^p>/dtau = -mu_p + (p/d) mu_2 <c^p> = -(K_d/d) scale_p R_p; <c^p> = rows . a
        moments = -(self.kd / self.dim) * self.system.scale[2:] * residual
        da_dtau = np.linalg.solve(self.rows, moments)
        ds_dtau = 2 * self.kd * w
        out = np.empty_like(y)
        out[0] = -(2 / self.dim) * self.kd * m2 / ds_dtau
        out[1:self.order] = da_dtau / ds_dtau
        out[self.order] = 1.0 / ds_dtau
        out[self.order + 1] = np.exp(-0.5 * ln_t) / w
        return out


def evolve_sonine(eps, dim: int, times_s, a2_0: float = 0.0, a3_0: float = 0.0, order="a2",
                  linearised: bool = False, rtol: float = 1e-11, atol: float = 1e-14) -> dict:
    r"""Free cooling by the time-dependent Sonine theory of order k0, from (a2_0, a3_0) and T = T0.

    Integrates, in s (collisions per particle) from s = 0 with :func:`scipy.integrate.solve_ivp`
    (DOP853, ``rtol``, ``atol``),

        d lnT/ds = -(2/d) mu_2 / (ds/dtau),       d<c^p>/ds = [-mu_p + (p/d) mu_2 <c^p>] / (ds/dtau),
        ds/dtau = omega/nu0 = 2 K_d omega/omega_M,   dt/ds = (T0/T)^{1/2} omega_M/omega,

    p = 4..2 k0 (the rows of (eq:mu2mup) with d/dtau on the left; p = 4 is
    da2/dtau = (4/d)(1 + a2) mu_2 - 4 mu_4/[d(d+2)], p = 6 is
    d(3 a2 - a3)/dtau = [-mu_6 + (6/d) <c^6> mu_2]/M_3).  mu_p are the exact quadratic forms
    (eq:mupviaDelta) of f truncated after a_k0, in full or with every product of coefficients
    dropped (``linearised``), and omega the collision frequency of the same f (module docstring).

    ``order``: "a2" (k0 = 2, a3 = 0), "a2a3" (k0 = 3) or an integer k0 in [2, 10] (a_4..a_k0 start
    at 0).  Cooling state only (no thermostat).  eps in (0, 1], d = 2, 3; ``times_s`` >= 0 increasing.

    Returns a dict of arrays over ``times_s``: ``s``; ``t`` in units of the initial Maxwellian mean
    free time 1/omega_M(T0); ``tau`` = Int nu0(T) dt; ``lnT`` = ln(T/T0) and ``T`` = T/T0;
    ``a2`` .. ``a<k0>`` (``a3`` is 0 for k0 = 2); ``cooling_rate`` = -d lnT/ds, whose first orders are
    ((1 - eps^2)/d)(1 + 3a2/16 + a3/64)/(1 - a2/16 - a3/64) (exact for the linearised a2-a3 theory);
    ``collision_frequency`` = omega/omega_M(T0).  Also ``eps``, ``dim``, ``order``, ``linearised``.
    From a Maxwellian the slopes at s = 0 are exact (:func:`initial_slopes`); at long times the a_k
    reach the steady theory of the same closure and lnT falls at its constant rate (Haff's law in s).
    """
    e = check_restitution(eps, "eps")
    d = check_dim(dim)
    k0 = _order(order)
    s = check_times(times_s)
    a2_0, a3_0 = float(a2_0), float(a3_0)
    if not (np.isfinite(a2_0) and np.isfinite(a3_0)):
        raise ParameterError("a2_0 and a3_0 must be finite")
    if k0 == 2 and a3_0 != 0.0:
        raise ParameterError("order 'a2' has a3 = 0: give a3_0 only with order 'a2a3' or k0 >= 3")
    rates = _Rates(e, d, k0, bool(linearised))
    y0 = np.zeros(k0 + 2)
    y0[1] = a2_0
    if k0 >= 3:
        y0[2] = a3_0
    y = np.empty((y0.size, s.size))
    y[:, s == 0.0] = y0[:, None]
    later = s > 0.0
    if np.any(later):
        sol = solve_ivp(rates, (0.0, float(s[-1])), y0, method="DOP853", t_eval=s[later], rtol=rtol, atol=atol)
        if not sol.success:
            raise ParameterError(f"the Sonine ODEs could not be integrated to s = {s[-1]:g}: {sol.message}")
        y[:, later] = sol.y
    coeffs = y[1:k0]
    m2, w = np.array([rates.mu2_omega(c) for c in coeffs.T]).T.reshape(2, -1)
    out = {"s": s, "t": y[k0 + 1], "tau": y[k0], "lnT": y[0], "T": np.exp(y[0]), "a2": coeffs[0],
           "a3": coeffs[1] if k0 >= 3 else np.zeros_like(s)}
    for k in range(4, k0 + 1):
        out[f"a{k}"] = coeffs[k - 2]
    out["cooling_rate"] = m2 / (d * w)
    out["collision_frequency"] = w * np.exp(0.5 * y[0])
    out.update(eps=e, dim=d, order=k0, linearised=bool(linearised))
    return out
