r"""First-Sonine theory of the cooling state of rough spheres (d = 3) and disks (d = 2).

Reduced variables: c = v/sqrt(2 T_tr/m), w = omega/sqrt(2 T_rot/I), I = kappa m sigma^2/4,
d_r = d(d-1)/2 spin components (a vector in d = 3, a scalar about z in d = 2), theta = T_rot/T_tr.
Besides theta the cooling state carries the cumulants

    a20 = 4<c^4>/[d(d+2)] - 1,   a02 = 4<w^4>/[d_r(d_r+2)] - 1,   a11 = 4<c^2 w^2>/(d d_r) - 1.

Trial distribution (first Sonine approximation; Santos, Kremer & Garzo, Phys. Fluids 22, 083303,
2010; Vega Reyes, Santos & Kremer, Phys. Rev. E 89, 020202, 2014):

    f = f_M(c) f_M(w) [1 + a20 S2_d(c^2) + a02 S2_dr(w^2) + a11 S1_d(c^2) S1_dr(w^2)],
    S1_n(x) = n/2 - x,   S2_n(x) = x^2/2 - (n+2) x/2 + n(n+2)/8,

Laguerre polynomials in n dimensions, normalised so that the three definitions above hold exactly
for f.  Production rates J[psi] = < sum over the pair of Delta psi >, the average over two such
particles with the collision weight Theta(g.n)(g.n), for psi in {1, c^2, W^2, c^4, W^4, c^2 W^2}
(W = sqrt(theta) w, the spin in the units of c: (m/2)W^2 is the rotational energy in units of
T_tr).  By isotropy n is fixed along the last axis.  With G = (c1 + c2)/2 and g = c1 - c2
(independent Gaussians of variance 1/4 and 1 per component) the rule of
:func:`sonine.theory.rough.rough_collision` is linear in (G, g, W1, W2):

    g_ct = g - g_n n + (W1 + W2) x n / sqrt(kappa),   q = (1 + eps) g_n n / 2 + eta g_ct,
    c1' = c1 - q,  c2' = c2 + q,  W_i' = W_i - (eta/sqrt(kappa)) n x g_ct,
    eta = kappa(1 + beta)/[2(1 + kappa)],

so every Delta psi is a polynomial and J is a Gaussian moment of a polynomial times g_n Theta(g_n):
computed exactly by a small polynomial algebra (exponent matrix and coefficients; the expectation
is a product of one-dimensional moments).  A monomial of spin degree k carries theta^{k/2}; the
Sonine weights carry none, so one build per (eps, beta, kappa, d) gives every J as a polynomial in
sqrt(theta), linear in (a20, a02, a11) (products of cumulants dropped).

Cooling state: every reduced moment is stationary, so with <c^2> = d/2, <W^2> = theta d_r/2,
<c^4> = d(d+2)(1 + a20)/4, <W^4> = theta^2 d_r(d_r+2)(1 + a02)/4, <c^2 W^2> = theta d d_r(1 + a11)/4:

    J[c^2]/<c^2> = J[W^2]/<W^2>,               J[c^4] = 2 J[c^2] <c^4>/<c^2>,
    J[W^4] = 2 J[W^2] <W^4>/<W^2>,             J[c^2 W^2] = <c^2 W^2> (J[c^2]/<c^2> + J[W^2]/<W^2>).

Linearised: the J's and the moments are linear in the a's and each product of a linear J with a
moment factor (1 + a) is expanded to first order (the van Noije-Ernst choice of the smooth a2, to
which a20 reduces at beta = -1); theta is kept nonlinear.  The cooling rate per collision per
particle (s counts the collisions, as in :func:`sonine.theory.rough.rough_cooling_rate`) is
-d lnT_tr/ds = -J[c^2]/(d J[1]), J[1] the collision weight, also expanded to first order in the a's.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq, root

from sonine._validate import ParameterError, check_dim
from sonine.theory.rough import UNIFORM_INERTIA, _array, temperature_ratio

__all__ = ["RoughCumulants", "rough_cumulants", "rough_production_rates"]

#: The quantities whose production rates are built, in this order.
PSI = ("1", "c2", "W2", "c4", "W4", "c2W2")


class RoughCumulants(NamedTuple):
    """The cooling state of the first-Sonine theory (floats, or arrays over the broadcast inputs).

    ``theta`` = T_rot/T_tr; ``a20``, ``a02``, ``a11`` the cumulants; ``cooling_rate`` = -d lnT_tr/ds
    per collision per particle; ``theta_maxwellian`` the two-temperature (Maxwellian) theta.
    """

    theta: float
    a20: float
    a02: float
    a11: float
    cooling_rate: float
    theta_maxwellian: float


# -- a polynomial algebra over (G, g, w1, w2): (exponents (n, nvar) int, coefficients (n,)) ---------------

_BASE = 16  # exponents stay below 16 (degree <= 8 here): each row packs into one int64 key


def _reduce(e: np.ndarray, c: np.ndarray):
    """Merge equal monomials and drop exact zeros."""
    weights = _BASE ** np.arange(e.shape[1], dtype=np.int64)
    keys, first, inverse = np.unique(e @ weights, return_index=True, return_inverse=True)
    coef = np.bincount(inverse.ravel(), weights=c, minlength=keys.size)
    keep = coef != 0.0
    return e[first][keep], coef[keep]


def _mul(p, q):
    e = (p[0][:, None, :] + q[0][None, :, :]).reshape(-1, p[0].shape[1])
    return _reduce(e, np.outer(p[1], q[1]).ravel())


def _add(*terms):
    """Sum of (scale, poly) terms."""
    return _reduce(np.concatenate([p[0] for _, p in terms]), np.concatenate([s * p[1] for s, p in terms]))


def _constant(value: float, nvar: int):
    return np.zeros((1, nvar), dtype=np.int64), np.array([float(value)])


def _norm2(rows: np.ndarray):
    """sum_k (rows[k] . x)^2 as a polynomial: the quadratic form x^T (R^T R) x."""
    nvar = rows.shape[1]
    gram = rows.T @ rows
    i, j = np.triu_indices(nvar)
    e = np.zeros((i.size, nvar), dtype=np.int64)
    np.add.at(e, (np.arange(i.size), i), 1)
    np.add.at(e, (np.arange(i.size), j), 1)
    return _reduce(e, np.where(i == j, 1.0, 2.0) * gram[i, j])


def _laguerre(x2, n: int, order: int):
    """S1_n(x) = n/2 - x or S2_n(x) = x^2/2 - (n+2)x/2 + n(n+2)/8 of the polynomial x2 = x^2."""
    one = _constant(1.0, x2[0].shape[1])
    if order == 1:
        return _add((n / 2, one), (-1.0, x2))
    return _add((0.5, _mul(x2, x2)), (-(n + 2) / 2, x2), (n * (n + 2) / 8, one))


# -- the collision as a linear map of the variables x = (G, g, w1, w2) -----------------------------------


def _cross_spin(a: np.ndarray, d: int) -> np.ndarray:
    """a x n for spin rows a (d_r, nvar), n the last unit vector: rows (d, nvar)."""
    if d == 3:
        return np.stack([a[1], -a[0], np.zeros_like(a[0])])
    return np.stack([-a[0], np.zeros_like(a[0])])  # (a z) x y = -a x


def _cross_n(b: np.ndarray, d: int) -> np.ndarray:
    """n x b for velocity rows b (d, nvar): rows (d_r, nvar) (in d = 2 the z component)."""
    if d == 3:
        return np.stack([-b[1], b[0], np.zeros_like(b[0])])
    return -b[:1]  # y x b = -b_x z


def _collision_map(eps: float, beta: float, kappa: float, d: int) -> dict:
    """Rows (component, variable) of the linear forms of c1, c2, W1, W2 before and after the collision."""
    dr = d * (d - 1) // 2
    nvar = 2 * d + 2 * dr
    eye = np.eye(nvar)
    big_g, g, w1, w2 = eye[:d], eye[d:2 * d], eye[2 * d:2 * d + dr], eye[2 * d + dr:]
    eta = kappa * (1 + beta) / (2 * (1 + kappa))
    normal = np.zeros_like(g)
    normal[d - 1] = g[d - 1]
    slip = g - normal + _cross_spin(w1 + w2, d) / math.sqrt(kappa)
    q = 0.5 * (1 + eps) * normal + eta * slip
    dw = -(eta / math.sqrt(kappa)) * _cross_n(slip, d)
    c1, c2 = big_g + 0.5 * g, big_g - 0.5 * g
    return {"c1": c1, "c2": c2, "W1": w1, "W2": w2, "c1'": c1 - q, "c2'": c2 + q, "W1'": w1 + dw, "W2'": w2 + dw}


def _moment_table(d: int, dr: int, top: int) -> np.ndarray:
    """m[v, p] = E[x_v^p] over the Gaussians of variance 1/4 (G), 1 (g), 1/2 (w); the normal
    component g_n carries the collision weight: E[g_n^p g_n Theta(g_n)] = E|g_n|^(p+1)/2."""
    var = np.array([0.25] * d + [1.0] * d + [0.5] * (2 * dr))
    p = np.arange(top + 1)
    dfact = np.array([math.prod(range(k - 1, 0, -2)) if k % 2 == 0 else 0.0 for k in p], dtype=float)
    m = dfact[None, :] * var[:, None] ** (p[None, :] / 2)
    m[2 * d - 1] = [2 ** ((k + 1) / 2) * math.gamma((k + 2) / 2) / (2 * math.sqrt(math.pi)) for k in p]
    return m


def _expect_product(p, q, table: np.ndarray) -> float:
    """E[p q] without forming the product: sum_ij p_i q_j prod_v m[v, e_i + e_j]."""
    e = p[0][:, None, :] + q[0][None, :, :]
    cols = np.arange(e.shape[-1])
    vals = np.prod(table[cols, e], axis=-1)
    return float(p[1] @ vals @ q[1])


@functools.lru_cache(maxsize=256)
def _production_cached(eps: float, beta: float, kappa: float, d: int) -> np.ndarray:
    dr = d * (d - 1) // 2
    nvar = 2 * d + 2 * dr
    rows = _collision_map(eps, beta, kappa, d)
    sq = {k: _norm2(v) for k, v in rows.items()}
    one = _constant(1.0, nvar)

    def per_particle(name, i, tick):
        """psi of particle i before (tick "") or after (tick "'") the collision."""
        factors = {"c2": ("c",), "W2": ("W",), "c4": ("c", "c"), "W4": ("W", "W"), "c2W2": ("c", "W")}[name]
        poly = sq[f"{factors[0]}{i}{tick}"]
        return poly if len(factors) == 1 else _mul(poly, sq[f"{factors[1]}{i}{tick}"])

    delta = {"1": one}
    for name in PSI[1:]:
        delta[name] = _add(*((sign, per_particle(name, i, tick)) for i in (1, 2)
                             for sign, tick in ((1.0, "'"), (-1.0, ""))))
    weights = [one,
               _add((1.0, _laguerre(sq["c1"], d, 2)), (1.0, _laguerre(sq["c2"], d, 2))),
               _add((1.0, _laguerre(sq["W1"], dr, 2)), (1.0, _laguerre(sq["W2"], dr, 2))),
               _add((1.0, _mul(_laguerre(sq["c1"], d, 1), _laguerre(sq["W1"], dr, 1))),
                    (1.0, _mul(_laguerre(sq["c2"], d, 1), _laguerre(sq["W2"], dr, 1))))]
    table = _moment_table(d, dr, 12)
    out = np.zeros((len(PSI), 5, 4))
    for i, name in enumerate(PSI):
        e, c = delta[name]
        spin = e[:, 2 * d:].sum(axis=1)
        for k in np.unique(spin):
            bucket = (e[spin == k], c[spin == k])
            out[i, k] = [_expect_product(bucket, wt, table) for wt in weights]
    out.setflags(write=False)
    return out


def _checked(restitution, roughness, inertia, dim):
    d = check_dim(dim)
    e = _array(restitution, "restitution", 0.0, 1.0, True, "normal restitution eps")
    b = _array(roughness, "roughness", -1.0, 1.0, False, "tangential restitution beta")
    if inertia is None:
        inertia = UNIFORM_INERTIA[d]
    k = _array(inertia, "inertia", 0.0, np.inf, True, "kappa = 4I/(m sigma^2)")
    return e, b, k, d


def _key(x) -> float:
    return round(float(x), 12)


def rough_production_rates(restitution, roughness, inertia=None, dim: int = 3) -> dict:
    r"""The first-Sonine production rates J[psi] of rough particles as polynomials in sqrt(theta).

    J[psi] = sum_k theta^{k/2} (J_k0 + J_k1 a20 + J_k2 a02 + J_k3 a11), k = 0..4 the spin degree,
    for psi = 1 (the collision weight), c^2, W^2, c^4, W^4, c^2 W^2 (module docstring: sum over
    the pair of psi' - psi, weight Theta(g.n)(g.n), c and W = sqrt(theta) w in units of
    sqrt(2 T_tr/m), the pair's Maxwellian density normalised to 1).  Exact (a finite sum of
    Gaussian moments); built once per rounded (eps, beta, kappa, d) and cached.  At a = 0,
    J[c^2]/J[1] = -2(d-1)(A - B theta), J[W^2]/J[1] = -2(d-1)(C theta - B) with the A, B, C of
    :func:`sonine.theory.rough.rough_coefficients`.  Scalar inputs: restitution eps in (0, 1],
    roughness beta in [-1, 1], inertia kappa > 0 (None: 2/5 in d = 3, 1/2 in d = 2), dim 2 or 3.
    Returns {psi: read-only array (5, 4)}.
    """
    e, b, k, d = _checked(restitution, roughness, inertia, dim)
    if e.ndim or b.ndim or k.ndim:
        raise ParameterError("restitution, roughness and inertia must be single numbers here (one build per point)")
    table = _production_cached(_key(e), _key(b), _key(k), d)
    return dict(zip(PSI, table))


def _evaluate(j: np.ndarray, theta: float) -> np.ndarray:
    """(J at a = 0, dJ/da) of one psi at theta: shape (4,)."""
    return (theta ** (np.arange(5) / 2)) @ j


def _residual(y, j: dict, d: int, dr: int) -> np.ndarray:
    theta, a = y[0], np.asarray(y[1:])
    if theta <= 0:
        return np.full(4, 1e3 * (1 - theta))
    r = {name: _evaluate(j[name], theta) for name in PSI}
    lin = {name: v[0] + v[1:] @ a for name, v in r.items()}
    c2, w2 = r["c2"][0], r["W2"][0]
    m4, mw4, mcw = d * (d + 2) / 4, theta**2 * dr * (dr + 2) / 4, theta * d * dr / 4
    return np.array([
        lin["c2"] / (d / 2) - lin["W2"] / (theta * dr / 2),
        (lin["c4"] - (d + 2) * (lin["c2"] + c2 * a[0])) / m4,
        (lin["W4"] - (dr + 2) * theta * (lin["W2"] + w2 * a[1])) / mw4,
        (lin["c2W2"] - theta * dr / 2 * (lin["c2"] + c2 * a[2]) - d / 2 * (lin["W2"] + w2 * a[2])) / mcw,
    ])


def _rate(j: dict, theta: float, a: np.ndarray, d: int) -> float:
    """-d lnT_tr/ds = -J[c^2]/(d J[1]), expanded to first order in the a's."""
    c2, one = _evaluate(j["c2"], theta), _evaluate(j["1"], theta)
    return float(-(c2[0] + c2[1:] @ a - c2[0] * (one[1:] @ a) / one[0]) / (d * one[0]))


def _smooth(j: dict, d: int, theta_m: float) -> RoughCumulants:
    """beta = -1: translation is a smooth gas, the spin never changes."""
    c2, c4 = j["c2"][0], j["c4"][0]
    den = c4[1] - (d + 2) * (c2[1] + c2[0])
    a20 = 0.0 if c2[0] == 0 else float(-(c4[0] - (d + 2) * c2[0]) / den)
    a = np.array([a20, 0.0, 0.0])
    return RoughCumulants(theta_m, a20, math.nan, 0.0, _rate(j, 0.0, a, d), theta_m)


def _augmented(theta: float, j: dict, d: int, dr: int) -> np.ndarray:
    """[r0 | M] with residual = r0 + M a at this theta (the residuals are affine in the a's)."""
    r0 = _residual(np.array([theta, 0.0, 0.0, 0.0]), j, d, dr)
    return np.column_stack([r0] + [_residual(np.r_[theta, unit], j, d, dr) - r0 for unit in np.eye(3)])


def _physical(theta: float, a: np.ndarray, d: int, dr: int) -> bool:
    """<c^4> >= <c^2>^2, <w^4> >= <w^2>^2 and <c^2 w^2> > 0: beyond these the linear theory has failed."""
    return bool(theta > 0 and a[0] > -2 / (d + 2) and a[1] > -2 / (dr + 2) and a[2] > -1)


def _scan(j: dict, d: int, dr: int, theta_m: float):
    """The physical root nearest theta_m (in ln theta) of det[r0 | M] = det(M) times the theta residual
    with the a's eliminated (continuous where that residual has poles), or None."""
    grid = theta_m * np.logspace(-1.5, 1.5, 121)
    det = np.array([np.linalg.det(_augmented(t, j, d, dr)) for t in grid])
    best = None
    for i in np.flatnonzero(np.sign(det[:-1]) * np.sign(det[1:]) < 0):
        theta = brentq(lambda t: np.linalg.det(_augmented(t, j, d, dr)), grid[i], grid[i + 1], xtol=1e-14)
        m = _augmented(theta, j, d, dr)
        a = np.linalg.solve(m[1:, 1:], -m[1:, 0])
        nearer = best is None or abs(math.log(theta / theta_m)) < abs(math.log(best[0] / theta_m))
        if nearer and _physical(theta, a, d, dr):
            best = theta, a
    return best


def _one_point(e: float, b: float, k: float, d: int) -> RoughCumulants:
    dr = d * (d - 1) // 2
    j = dict(zip(PSI, _production_cached(_key(e), _key(b), _key(k), d)))
    theta_m = float(temperature_ratio(e, b, k, d))
    if b == -1.0:
        return _smooth(j, d, theta_m)
    sol = root(_residual, np.array([theta_m, 0.0, 0.0, 0.0]), args=(j, d, dr), method="hybr", tol=1e-13)
    found = (float(sol.x[0]), sol.x[1:]) if sol.success and _physical(sol.x[0], sol.x[1:], d, dr) else None
    found = found or _scan(j, d, dr, theta_m)
    if found is None:
        return RoughCumulants(math.nan, math.nan, math.nan, math.nan, math.nan, theta_m)
    theta, a = found
    return RoughCumulants(float(theta), float(a[0]), float(a[1]), float(a[2]), _rate(j, theta, a, d), theta_m)


def rough_cumulants(restitution, roughness, inertia=None, dim: int = 3) -> RoughCumulants:
    r"""The cooling state of rough spheres (d = 3) or disks (d = 2) in the first Sonine approximation.

    Solves the four stationarity conditions of the module docstring for theta = T_rot/T_tr and the
    cumulants a20, a02, a11 (linear in the a's, theta nonlinear; Santos, Kremer & Garzo, Phys.
    Fluids 22, 083303, 2010), from the Maxwellian theta of
    :func:`sonine.theory.rough.temperature_ratio` and a = 0 (scipy ``root``, hybr).  cooling_rate
    is -d lnT_tr/ds, s the collisions per particle.  Where a02 grows past about 1 (negative beta at
    strong inelasticity; a wider band in d = 2) the linear theory is outside its range: a02 has a
    pole there and the equations may have several roots or no physical one (a20 > -2/(d+2),
    a02 > -2/(d_r+2), a11 > -1).  If hybr fails or lands outside those bounds, the physical root
    nearest the Maxwellian theta (in ln theta) is taken; with none, theta, the a's and cooling_rate
    are nan.  The limit beta -> -1 is singular (theta -> inf; a20 does not tend to the smooth a2).

    restitution eps in (0, 1], roughness beta in [-1, 1], inertia kappa = 4I/(m sigma^2) > 0
    (None: the uniform body, 2/5 in d = 3 and 1/2 in d = 2), dim 2 or 3; array inputs broadcast
    (one solve per point).  eps = beta = 1: the elastic equilibrium theta = 1, a = 0.  beta = -1:
    rotation decouples; a20 is the smooth first-Sonine a2 (van Noije & Ernst), theta the Maxwellian
    theory's (inf; nan at eps = 1), a11 = 0 (translation and spin stay independent) and a02 = nan
    (the spin keeps whatever law it started with).  Returns :class:`RoughCumulants`.
    """
    e, b, k, d = _checked(restitution, roughness, inertia, dim)
    shape = np.broadcast_shapes(e.shape, b.shape, k.shape)
    points = [_one_point(float(x), float(y), float(z), d)
              for x, y, z in zip(*(np.broadcast_to(v, shape).ravel() for v in (e, b, k)))]
    if not shape:
        return points[0]
    return RoughCumulants(*(np.array(col).reshape(shape) for col in zip(*points)))
