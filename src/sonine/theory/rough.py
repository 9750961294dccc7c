r"""Rough spheres (d = 3) and disks (d = 2): the two-temperature theory of translation and rotation.

Collision rule (Huthmann & Zippelius, Phys. Rev. E 56, R6275, 1997; Luding, Huthmann, McNamara
& Zippelius, Phys. Rev. E 58, 3416, 1998).  Equal particles of mass m, diameter sigma and moment
of inertia I = kappa m sigma^2/4 (kappa = 2/5 for a uniform sphere, 1/2 for a uniform disk);
n the unit vector from 1 to 2, g = v1 - v2, collision when g.n > 0; contact slip

    g_ct = g - (g.n) n + (sigma/2)(w1 + w2) x n       (in d = 2, w is the scalar spin about z).

The normal contact velocity becomes -eps times itself and g_ct -> -beta g_ct (beta in [-1, 1]:
-1 smooth, +1 perfectly rough), with the impulse Q = (m/2)[(1+eps)(g.n) n + 2 eta g_ct],

    eta = kappa (1 + beta) / [2 (1 + kappa)],
    v1' = v1 - Q/m,  v2' = v2 + Q/m,  w1' = w1 - (1+beta)/(sigma(1+kappa)) n x g_ct,  w2' likewise,

and the pair loses  (m/4)[(1 - eps^2)(g.n)^2 + (kappa/(1+kappa))(1 - beta^2)|g_ct|^2]  of energy;
momentum and the angular momentum about the contact point are conserved.

Two-temperature theory.  Temperatures per degree of freedom, d_r = d(d-1)/2 rotational degrees:
T_tr = m<v^2>/d, T_rot = I<w^2>/d_r, energy per particle (d/2) T_tr + (d_r/2) T_rot.  Averaging the
pair's translational and rotational energy changes over independent Maxwellians (velocity at
T_tr, spin at T_rot) with the collision weight Theta(g.n)(g.n): the d - 1 slip components are
independent Gaussians of variance 2T_tr/m + 2T_rot/(kappa m), <(g.n)^2> = 4T_tr/m, so

    <Delta E_tr>  = -2(d-1) [A T_tr - B T_rot],     <Delta E_rot> = -2(d-1) [C T_rot - B T_tr],
    A = (1 - eps^2)/(2(d-1)) + eta(1 - eta),  B = eta^2/kappa,  C = (eta/kappa)(1 - eta/kappa).

In s, collisions per particle (pair selection depends only on the velocities, so the collision
frequency is the Maxwellian omega_M(T_tr)): dT_tr/ds = <Delta E_tr>/d, dT_rot/ds = <Delta E_rot>/d_r,

    dT_tr/ds  = -(2(d-1)/d)   [A T_tr - B T_rot],
    dT_rot/ds = -(2(d-1)/d_r) [C T_rot - B T_tr].

For d = 3 both prefactors are 4/3: with ds/dt = nu (the Maxwellian collision frequency per
particle at T_tr) these are dT_tr/dt = -(4 nu/3)[A T_tr - B T_rot] and the same for T_rot (A the
(1 - eps^2)/4 + eta(1 - eta) of the 3-d literature).  For d = 2 (d_r = 1) the prefactors are 1
and 2.  beta = -1 gives eta = B = C = 0: rotation decouples and -d lnT_tr/ds = (1 - eps^2)/d as for
smooth particles; eps = beta = 1 gives A = B = C = kappa/(1+kappa)^2 and conserves the energy.
This is the lowest (Maxwellian) approximation: the cumulants a20, a02, a11 of the real
distribution shift the rates slightly (Santos, Kremer & Garzo, Phys. Fluids 22, 083303, 2010);
their first-Sonine theory, with its corrected theta, is :mod:`sonine.theory.rough_cumulants`.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from sonine._validate import ParameterError, check_dim, check_times

__all__ = [
    "UNIFORM_INERTIA",
    "evolve_rough",
    "rough_coefficients",
    "rough_collision",
    "rough_cooling_rate",
    "rough_energy_loss",
    "temperature_ratio",
    "theta_relaxation_rate",
]

#: kappa = 4I/(m sigma^2) of a uniform sphere (d = 3) and a uniform disk (d = 2).
UNIFORM_INERTIA = {3: 0.4, 2: 0.5}


def _array(value, name: str, lo: float, hi: float, lo_open: bool, what: str) -> np.ndarray:
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} ({what}) must be a number, got {value!r}") from None
    below = x <= lo if lo_open else x < lo
    if not np.all(np.isfinite(x)) or np.any(below) or np.any(x > hi):
        bracket = "(" if lo_open else "["
        top = "inf)" if hi == np.inf else f"{hi:g}]"
        raise ParameterError(f"{name} ({what}) must lie in {bracket}{lo:g}, {top}, got {value!r}")
    return x


def _parameters(eps, beta, kappa):
    e = _array(eps, "eps", 0.0, 1.0, True, "normal restitution")
    b = _array(beta, "beta", -1.0, 1.0, False, "tangential restitution")
    k = _array(kappa, "kappa", 0.0, np.inf, True, "reduced moment of inertia 4I/(m sigma^2)")
    return e, b, k


def _rot_dof(d: int) -> int:
    return d * (d - 1) // 2


def rough_coefficients(eps, beta, kappa=0.4, dim: int = 3) -> dict:
    r"""A, B, C and eta of the two-temperature theory of rough particles (vectorised):

        eta = kappa(1 + beta)/[2(1 + kappa)],   A = (1 - eps^2)/(2(d-1)) + eta(1 - eta),
        B = eta^2/kappa,                        C = (eta/kappa)(1 - eta/kappa),

    so that dT_tr/ds = -(2(d-1)/d)[A T_tr - B T_rot], dT_rot/ds = -(2(d-1)/d_r)[C T_rot - B T_tr]
    in collisions per particle (module docstring; d = 3: Luding, Huthmann, McNamara & Zippelius,
    Phys. Rev. E 58, 3416, 1998).  eps in (0, 1], beta in [-1, 1], kappa > 0 (2/5 uniform
    sphere, 1/2 uniform disk), d = 2, 3.  Returns {"A", "B", "C", "eta"}, dimensionless.
    """
    d = check_dim(dim)
    e, b, k = _parameters(eps, beta, kappa)
    eta = k * (1 + b) / (2 * (1 + k))
    return {"A": (1 - e * e) / (2 * (d - 1)) + eta * (1 - eta), "B": eta * eta / k,
            "C": (eta / k) * (1 - eta / k), "eta": eta}


def _rate_matrix(eps, beta, kappa, d):
    """K of d(T_tr, T_rot)/ds = -K (T_tr, T_rot), as coefficient arrays (k11, k12, k21, k22)."""
    c = rough_coefficients(eps, beta, kappa, d)
    dr = _rot_dof(d)
    f = 2 * (d - 1)
    return f * c["A"] / d, -f * c["B"] / d, -f * c["B"] / dr, f * c["C"] / dr


def temperature_ratio(eps, beta, kappa=0.4, dim: int = 3):
    r"""theta = T_rot/T_tr of the cooling state of the two-temperature theory.

    d = 3: theta = h + sqrt(1 + h^2), h = (A - C)/(2B) (Luding et al., Phys. Rev. E 58, 3416, 1998).
    Any d: the positive root of d_r B theta^2 + (d C - d_r A) theta - d B = 0 (equal rates
    d lnT_tr/ds = d lnT_rot/ds), theta = [p + sqrt(p^2 + q)]/(2 d_r B) = 2 d B/[sqrt(p^2 + q) - p],
    p = d_r A - d C, q = 4 d d_r B^2 (the form without cancellation is used).  beta = -1 (B = 0):
    inf, the spin keeps its temperature while translation cools (nan at eps = 1 too, where nothing
    changes).  Ranges as in :func:`rough_coefficients`; vectorised.
    """
    d = check_dim(dim)
    c = rough_coefficients(eps, beta, kappa, d)
    dr = _rot_dof(d)
    a, b, cc = np.broadcast_arrays(c["A"], c["B"], c["C"])
    p = dr * a - d * cc
    root = np.sqrt(p * p + 4 * d * dr * b * b)
    with np.errstate(divide="ignore", invalid="ignore"):
        theta = np.where(p > 0, (p + root) / (2 * dr * b), 2 * d * b / (root - p))
    theta = np.where((b == 0) & (p > 0), np.inf, theta)
    theta = np.where((b == 0) & (p <= 0), np.nan, theta)
    return theta[()] if theta.ndim == 0 else theta


def rough_cooling_rate(eps, beta, kappa=0.4, dim: int = 3):
    r"""-d lnT_tr/ds = (2(d-1)/d)(A - B theta) in the cooling state (collisions per particle).

    Equal to -d lnT_rot/ds there.  beta = -1: (1 - eps^2)/d, the smooth-particle rate.
    Ranges as in :func:`rough_coefficients`; vectorised.
    """
    d = check_dim(dim)
    c = rough_coefficients(eps, beta, kappa, d)
    theta = temperature_ratio(eps, beta, kappa, d)
    with np.errstate(invalid="ignore"):
        bt = np.where(c["B"] == 0, 0.0, c["B"] * theta)
    return 2 * (d - 1) / d * (c["A"] - bt)


def theta_relaxation_rate(eps, beta, kappa=0.4, dim: int = 3):
    r"""lambda_theta, the linear rate of theta -> theta* per collision per particle:

        lambda_theta = 2(d-1) B [theta/d + 1/(d_r theta)]     (d = 3: (4/3) B (theta + 1/theta)),

    the slope of d theta/ds = theta [d lnT_rot/ds - d lnT_tr/ds] at the cooling state; it is the
    gap between the two eigenvalues of the linear (T_tr, T_rot) system.  0 at beta = -1.
    Ranges as in :func:`rough_coefficients`; vectorised.
    """
    d = check_dim(dim)
    b = rough_coefficients(eps, beta, kappa, d)["B"]
    theta = temperature_ratio(eps, beta, kappa, d)
    with np.errstate(invalid="ignore"):
        out = 2 * (d - 1) * b * (theta / d + 1 / (_rot_dof(d) * theta))
    return np.where(b == 0, 0.0, out)[()]


def evolve_rough(eps, beta, kappa, dim: int, times_s, theta0: float = 1.0,
                 rtol: float = 1e-11, atol: float = 1e-14) -> dict:
    r"""Two-temperature free cooling in collision count s from T_tr = T0, T_rot = theta0 T0.

    dT_tr/ds = -(2(d-1)/d)[A T_tr - B T_rot], dT_rot/ds = -(2(d-1)/d_r)[C T_rot - B T_tr]
    (:func:`rough_coefficients`; s counts accepted collisions per particle, what DSMC counts,
    at the Maxwellian collision frequency of T_tr).  The linear system is solved exactly: it is
    symmetric in z = (sqrt(d) T_tr, sqrt(d_r) T_rot), so z(s) = V exp(-Lambda s) V^T z(0) from
    its eigen-decomposition.  The time t, in units of 1/omega_M(T0), follows dt/ds = (T0/T_tr)^{1/2}
    (DOP853, ``rtol``, ``atol``).  theta tends to :func:`temperature_ratio` at the rate
    :func:`theta_relaxation_rate`.

    eps in (0, 1], beta in [-1, 1], kappa > 0, d = 2, 3, ``times_s`` >= 0 increasing, theta0 >= 0.
    Returns arrays over ``times_s``: ``s``, ``t``, ``T_tr`` = T_tr/T0, ``T_rot`` = T_rot/T0,
    ``theta`` = T_rot/T_tr, ``energy`` = [(d/2) T_tr + (d_r/2) T_rot]/T0; and the parameters.
    """
    d = check_dim(dim)
    e, b, k = (float(x) for x in _parameters(eps, beta, kappa))
    s = check_times(times_s)
    th0 = _array(theta0, "theta0", 0.0, np.inf, False, "initial T_rot/T_tr")
    if th0.ndim:
        raise ParameterError("theta0 (initial T_rot/T_tr) must be one number >= 0")
    dr = _rot_dof(d)
    k11, k12, k21, k22 = _rate_matrix(e, b, k, d)
    scale = np.sqrt([d, dr])
    sym = np.array([[k11, k12], [k21, k22]]) * scale[:, None] / scale[None, :]
    lam, vec = np.linalg.eigh(0.5 * (sym + sym.T))
    proj = vec.T @ (scale * np.array([1.0, float(th0)]))

    def temps(x):
        z = vec @ (proj[:, None] * np.exp(-np.outer(lam, np.atleast_1d(x))))
        return z / scale[:, None]

    tt = temps(s)
    t = np.zeros_like(s)
    later = s > 0
    if np.any(later):
        sol = solve_ivp(lambda x, _y: [temps(x)[0, 0] ** -0.5], (0.0, float(s[-1])), [0.0], method="DOP853",
                        t_eval=s[later], rtol=rtol, atol=atol)
        t[later] = sol.y[0]
    return {"s": s, "t": t, "T_tr": tt[0], "T_rot": tt[1], "theta": tt[1] / tt[0],
            "energy": 0.5 * (d * tt[0] + dr * tt[1]), "eps": e, "beta": b, "kappa": k, "dim": d}


def _cross(a, n, d):
    """a x n: (..., 3) x (..., 3) in d = 3; scalar spin a times z x n, shape (..., 2), in d = 2."""
    if d == 3:
        return np.cross(a, n)
    return a[..., None] * np.stack([-n[..., 1], n[..., 0]], axis=-1)


def _slip(g, n, w1, w2, sigma, d):
    gn = np.sum(g * n, axis=-1)
    return gn, g - gn[..., None] * n + 0.5 * sigma * _cross(w1 + w2, n, d)


def _shapes(v, n, w):
    v, n, w = (np.asarray(x, dtype=float) for x in (v, n, w))
    d = v.shape[-1]
    if d not in (2, 3) or n.shape[-1] != d:
        raise ParameterError("velocities and n must have a last axis of length 2 or 3 (the dimension)")
    if (d == 3 and w.shape[-1:] != (3,)) or (d == 2 and w.ndim != v.ndim - 1):
        raise ParameterError("spins must be 3-vectors in d = 3 and scalars (shape (...,)) in d = 2")
    return d


def rough_energy_loss(g, n, w1, w2, eps, beta, kappa=0.4, sigma=1.0, mass=1.0):
    r"""Energy lost by one collision of rough particles (>= 0, vectorised over pairs):

        -Delta E = (m/4) [(1 - eps^2)(g.n)^2 + (kappa/(1+kappa))(1 - beta^2) |g_ct|^2],
        g_ct = g - (g.n) n + (sigma/2)(w1 + w2) x n,

    ``g`` = v1 - v2 and unit ``n`` (from 1 to 2) of shape (..., d); spins ``w1``, ``w2`` of shape
    (..., 3) in d = 3, (...,) in d = 2 (about z).  Units of m g^2 (sigma w in units of g).
    Huthmann & Zippelius, Phys. Rev. E 56, R6275 (1997).
    """
    d = _shapes(g, n, w1)
    e, b, k = _parameters(eps, beta, kappa)
    gn, gct = _slip(np.asarray(g, float), np.asarray(n, float), np.asarray(w1, float), np.asarray(w2, float),
                    float(sigma), d)
    return 0.25 * mass * ((1 - e * e) * gn**2 + (k / (1 + k)) * (1 - b * b) * np.sum(gct**2, axis=-1))


def rough_collision(v1, v2, w1, w2, n, eps, beta, kappa=0.4, sigma=1.0):
    r"""Post-collision (v1', v2', w1', w2') of rough particles: the reference rule (module docstring).

    Q/m = (1/2)[(1 + eps)(g.n) n + (kappa/(1+kappa))(1 + beta) g_ct];  v1' = v1 - Q/m,
    v2' = v2 + Q/m;  w1' = w1 - (1 + beta)/(sigma (1 + kappa)) n x g_ct, w2' the same change
    (in d = 2 the scalar n_x g_ct,y - n_y g_ct,x).  Then (g'.n) = -eps (g.n) and g_ct' = -beta g_ct.
    Applied as given (the caller selects approaching pairs, g.n > 0).  Shapes as in
    :func:`rough_energy_loss`; pure numpy, vectorised over pairs; no mass enters.
    """
    d = _shapes(v1, n, w1)
    e, b, k = _parameters(eps, beta, kappa)
    v1, v2, w1, w2, n = (np.asarray(x, dtype=float) for x in (v1, v2, w1, w2, n))
    gn, gct = _slip(v1 - v2, n, w1, w2, float(sigma), d)
    q = 0.5 * ((1 + e)[..., None] * gn[..., None] * n + (k / (1 + k) * (1 + b))[..., None] * gct)
    spin = (1 + b) / (float(sigma) * (1 + k))
    if d == 3:
        dw = -spin[..., None] * np.cross(n, gct)
    else:
        dw = -spin * (n[..., 0] * gct[..., 1] - n[..., 1] * gct[..., 0])
    return v1 - q, v2 + q, w1 + dw, w2 + dw
