r"""The exact time-dependent homogeneous Boltzmann equation of a freely cooling gas, in scaled variables.

With c = v / sqrt(2T/m), dtau = nu0 dt (nu0 = n sigma^(d-1) v_T) and f the scaled distribution,

    d f / d tau = I[f, f] - lambda(tau) (d f + c f'(c)),     d ln T / d tau = -2 lambda,

where lambda = mu_2 / d of the current f keeps <c^2> = d/2 at every instant (and mass stays 1).
The collision operator is the steady solver's (:mod:`.operator`), on its nodes: with
f = exp(-W) h(c^2) and every equation multiplied by exp(W(c_n)),

    dh/dtau = R(h) - lambda S h - kappa h,    R(h) = exp(W) I[f, f] at the nodes,

S the scaling term of :func:`.scaling.hcs_scaling_term`.  lambda and kappa are fixed each instant
so that the discrete mass and <c^2> stay exactly constant: dh/dtau = (1 - P(h)) R(h) with P the
projection on span(S h, h) along the two moment functionals.  kappa is the mass the discrete
collision operator loses (zero in the continuum); its largest value is reported.

The time axis is s, the collisions per particle: ds/dtau = omega/nu0 = <nu(c)> = Int f nu d^dc,
nu(c) = beta1 Int d^dc2 f(c2) |c - c2| (2 K_d for a Maxwellian, K_3 = sqrt(2 pi)).  The equations
are integrated in s itself (d y/ds = (d y/dtau) / <nu>), with tau and ln T carried alongside, so
the requested s are hit without interpolation.

The weight is the steady solver's, W = b (sqrt(c^2 + b^2/4) - b/2) with b the estimated tail
exponent: h stays bounded by O(1) while the exponential tail fills in.  A Gaussian weight
(b = inf, exact for the start) lets h grow as exp(c^2 - b c) in the tail, and the collocation
turns unstable (odd-even growth of h) as the tail fills in; so does b = 2 b_tail at small eps.
The price of the tail weight is the start: the Maxwellian
h = exp(W - c^2) is a polynomial only approximately (a_2 = -2e-10 at s = 0, eps = 0.5, 60 nodes).
The system is stiff through nu(c) and the scaling term: implicit BDF with the exact Jacobian.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from sonine._validate import ParameterError, check_dim, check_restitution
from sonine.theory.boltzmann.basis import Resolution
from sonine.theory.boltzmann.diagnostics import coefficients_and_moments
from sonine.theory.boltzmann.operator import CollisionOperator
from sonine.theory.boltzmann.scaling import hcs_scaling_term
from sonine.theory.boltzmann.solution import maxwellian_start

__all__ = ["CoolingFlow", "solve_transient", "TRANSIENT_RTOL"]

#: relative tolerance of the integrator; the step change is the effect of dividing it by 10
TRANSIENT_RTOL = 1e-9


class CoolingFlow:
    """The right-hand side of the scaled cooling equation in s, and its Jacobian, on ``op``'s nodes.

    State y = (h_1 .. h_N, ln T, tau); d y / ds = F(h) / <nu>(h) with
    F = ((1 - P) R(h), -2 lambda, 1).  <nu>(h) = m0 @ (h * (V h)) (the frequency at the nodes,
    integrated against f with the moment rule).
    """

    def __init__(self, op: CollisionOperator):
        self.op = op
        self.n = op.basis.n
        self.scaling = hcs_scaling_term(op)
        self.m0 = op.moment_vector(lambda c: np.ones_like(c))
        self.m2 = op.moment_vector(lambda c: c * c)
        self.moments = np.vstack([self.m0, self.m2])
        self.kappa_max = 0.0

    def _multipliers(self, h: np.ndarray, r: np.ndarray):
        """(lambda, kappa, basis [S h, h], A^-1 M) with M (R - lambda S h - kappa h) = 0."""
        sh = self.scaling @ h
        span = np.column_stack([sh, h])
        amat = self.moments @ span
        ainv_m = np.linalg.solve(amat, self.moments)
        lam, kappa = ainv_m @ r
        return float(lam), float(kappa), span, ainv_m

    def frequency_mean(self, h: np.ndarray) -> float:
        """<nu> = omega / nu0 = Int f nu d^dc."""
        return float(self.m0 @ (h * (self.op.frequency @ h)))

    def rate(self, h: np.ndarray):
        """(dh/dtau, lambda, kappa, <nu>) at h."""
        r = self.op.collision(h)
        lam, kappa, span, ainv_m = self._multipliers(h, r)
        return r - span @ (ainv_m @ r), lam, kappa, self.frequency_mean(h)

    def __call__(self, _s: float, y: np.ndarray) -> np.ndarray:
        h = y[: self.n]
        dh, lam, kappa, omega = self.rate(h)
        self.kappa_max = max(self.kappa_max, abs(kappa))
        out = np.empty(self.n + 2)
        out[: self.n] = dh
        out[self.n] = -2.0 * lam
        out[self.n + 1] = 1.0
        return out / omega

    def jacobian(self, _s: float, y: np.ndarray) -> np.ndarray:
        """d (F / <nu>) / d y; F depends on h only, so the last two columns vanish.

        With J0 = dR/dh - lambda S - kappa 1: d((1 - P) R)/dh = (1 - P) J0 and
        d(lambda, kappa)/dh = A^-1 M J0 (A = M [S h, h], M the mass and <c^2> rows).
        """
        op, n = self.op, self.n
        h = y[:n]
        r = op.collision(h)
        lam, kappa, span, ainv_m = self._multipliers(h, r)
        j0 = op.collision_jacobian(h) - lam * self.scaling - kappa * np.eye(n)
        dmult = ainv_m @ j0
        big = np.zeros((n + 2, n + 2))
        big[:n, :n] = j0 - span @ dmult
        big[n, :n] = -2.0 * dmult[0]
        fvec = np.concatenate([r - span @ (ainv_m @ r), [-2.0 * lam, 1.0]])
        omega = self.frequency_mean(h)
        nu = op.frequency @ h
        domega = np.zeros(n + 2)
        domega[:n] = self.m0 * nu + (self.m0 * h) @ op.frequency
        return big / omega - np.outer(fvec, domega) / omega**2


def _integrate(flow: CoolingFlow, h0: np.ndarray, s_eval: np.ndarray, rtol: float):
    """solve_ivp (BDF) from s = 0 with y = (h0, 0, 0); returns the state at ``s_eval`` (columns)."""
    y0 = np.concatenate([h0, [0.0, 0.0]])
    # h to rtol of its core size (h ~ 1 in the core, far smaller in the tail at the start)
    atol = np.concatenate([np.full(h0.size, 1e-4 * rtol * np.max(np.abs(h0))), [rtol, rtol]])
    top = float(s_eval[-1])
    if top <= 0.0:
        return np.repeat(y0[:, None], s_eval.size, axis=1)
    sol = solve_ivp(flow, (0.0, top), y0, method="BDF", t_eval=s_eval, rtol=rtol, atol=atol,
                    jac=flow.jacobian)
    if not sol.success:
        raise RuntimeError(f"transient integration failed: {sol.message}")
    return sol.y


#: The observables whose largest change the step and refinement checks report.
CHECKED = ("lnT", "a2", "a3", "a4", "a5", "a6")


def largest_change(a: dict, b: dict) -> np.ndarray:
    """max over :data:`CHECKED` of |a[k] - b[k]|, at each time."""
    return np.max([np.abs(a[k] - b[k]) for k in CHECKED], axis=0)


def _observables(op: CollisionOperator, ys: np.ndarray) -> dict:
    """ln T, tau and a_2..a_10 for each column of ``ys``."""
    n = op.basis.n
    out = {"lnT": ys[n].copy(), "tau": ys[n + 1].copy()}
    coeffs = [coefficients_and_moments(op, ys[:n, j])[0] for j in range(ys.shape[1])]
    for p in range(2, 11):
        out[f"a{p}"] = np.array([c[p] for c in coeffs])
    return out


def solve_transient(eps: float, dim: int, times_s, resolution: Resolution | None = None, *,
                    rtol: float = TRANSIENT_RTOL, step_check: bool = True, refine_check: bool = False) -> dict:
    r"""The exact free cooling of a granular gas from a Maxwellian, at the collision counts ``times_s``.

    Solves d f/d tau = I[f, f] - lambda (d f + c f'(c)), lambda = mu_2/d of the current f
    (<c^2> = d/2 and mass 1 at every instant), d ln T/d tau = -2 lambda, with c = v/sqrt(2T/m),
    tau = Int nu0 dt and s the collisions per particle (ds/dtau = omega/nu0 = <nu(c)>), from
    f = exp(-c^2)/pi^(d/2) at s = 0 (T = T0, so ln T means ln(T/T0)).  Method of lines on
    the Chebyshev nodes of the steady solver (its weight), BDF in s.

    ``times_s``: non-negative collision counts per particle (any order).  ``resolution``:
    None is the steady solver's :meth:`Resolution.default` at (dim, eps).  ``rtol``: the integrator's relative
    tolerance; with ``step_check`` the run is repeated at rtol/10 and ``step_change`` is the
    largest change of (ln T, a_2..a_6) at each s; with ``refine_check`` it is repeated on the refined
    grid (:meth:`Resolution.refined`) and ``refinement_change`` is the same largest change (NaN
    without the check).  eps in (0, 1], d = 2, 3.

    Returns a dict of arrays over the requested s: s, tau, lnT, a2..a10, step_change,
    refinement_change; and
    eps, dim, seconds (one run), resolution, weight_b and kappa_max (the largest mass
    correction rate, a measure of the discretisation error).
    """
    e = check_restitution(eps)
    d = check_dim(dim)
    s = np.asarray(times_s, dtype=float).ravel()
    if s.size == 0 or not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ParameterError("times_s must be a non-empty list of finite collision counts >= 0")
    order = np.argsort(s, kind="stable")
    s_sorted = s[order]
    res = Resolution.default(d, e) if resolution is None else resolution
    op = CollisionOperator(e, d, res)
    h0 = maxwellian_start(op)
    start = time.perf_counter()
    flow = CoolingFlow(op)
    obs = _observables(op, _integrate(flow, h0, s_sorted, rtol))
    seconds = time.perf_counter() - start
    if step_check:
        tight = _observables(op, _integrate(CoolingFlow(op), h0, s_sorted, rtol / 10))
        change = largest_change(tight, obs)
    else:
        change = np.full(s.size, np.nan)
    if refine_check:
        fine = CollisionOperator(e, d, res.refined())
        refined = _observables(fine, _integrate(CoolingFlow(fine), maxwellian_start(fine), s_sorted, rtol))
        refinement = largest_change(refined, obs)
    else:
        refinement = np.full(s.size, np.nan)
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    out = {"s": s.copy()}
    for key, values in obs.items():
        out[key] = values[inverse]
    out.update(step_change=change[inverse], refinement_change=refinement[inverse], eps=e, dim=d, seconds=seconds,
               resolution=res, weight_b=op.b, kappa_max=flow.kappa_max)
    return out
