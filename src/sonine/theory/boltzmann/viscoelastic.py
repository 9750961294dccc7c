r"""The exact free cooling of viscoelastic particles: the transient Boltzmann solve with eps(g_n).

For viscoelastic particles the normal restitution depends on the normal impact speed,
eps = eps(v*) in the [1/4] Pade form, v* = (delta/C1)^(1/2) (g_n/v_T)^(1/10), and the reduced
dissipation delta = delta0 (T/T0)^(1/10) falls as the gas cools
(:mod:`sonine.theory.viscoelastic`).  In the scaled variables c = v/v_T the normal approach
speed u = a2 - a1 is g_n/v_T itself, so

    d f/d tau = I_delta[f, f] - lambda (d f + c f'(c)),   d ln T/d tau = -2 lambda,   delta = delta0 e^(lnT/10),

with lambda = mu_2/d of the current f and the collision operator I_delta of the exact solver
(:mod:`.operator`) whose gain follows eps(u) (:func:`._kernels.gain_points_speed_dependent`;
the loss nu f does not depend on eps).  Where eps enters: for a constant eps the gain's inner
t-integral has the closed-form change of variables u = t/k; with eps(u) the collision moves
particle 1's normal component by T(u) = u (1 + eps(u))/2, which is inverted by Newton at every
quadrature point, and the non-analytic u^(1/10) at grazing impact is handled by graded panels.
The integrals over e stay numerical, as for constant eps.

The operator depends on delta only through its gain tensor G(delta), which is smooth in delta;
G is built at M Chebyshev nodes of [delta_lo, delta0] (the range the run covers, estimated from
the first-Sonine ODEs and widened) and interpolated as a polynomial in delta along the run,
ln T carrying delta.  The integrator is the cooling state's (:class:`.transient.CoolingFlow`,
BDF in s with the exact Jacobian), with the ln T column that delta adds and the physical time t
(units of the initial Maxwellian mean free time 1/omega_M(T0)) carried alongside:
dt/ds = 2 K_d e^(-lnT/2) / <nu>.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from sonine._validate import ParameterError, check_dim, check_positive
from sonine.theory.boltzmann import _kernels as kern
from sonine.theory.boltzmann.basis import (
    ChebyshevBasis,
    Resolution,
    SpeedGrid,
    gauss_legendre,
    panel_rule,
    weight_exponent,
)
from sonine.theory.boltzmann.operator import CollisionOperator
from sonine.theory.boltzmann.solution import maxwellian_start
from sonine.theory.boltzmann.transient import TRANSIENT_RTOL, CoolingFlow, _observables, largest_change
from sonine.theory.collision import collision_prefactor
from sonine.theory.polynomials import sonine_polynomial
from sonine.theory.viscoelastic import PADE_COEFFICIENTS, evolve_viscoelastic, maxwell_pair_moments

__all__ = [
    "ViscoelasticFlow",
    "ViscoelasticOperator",
    "delta_range",
    "maxwell_equivalent_restitution",
    "solve_transient_viscoelastic",
    "viscoelastic_operator_slopes",
]

_PADE = np.array(PADE_COEFFICIENTS)
_C1 = PADE_COEFFICIENTS[1]
#: Chebyshev nodes in delta of the interpolated operator (see :func:`solve_transient_viscoelastic`)
DELTA_NODES = 5


def maxwell_equivalent_restitution(delta: float) -> float:
    """The constant eps that cools a Maxwellian at the rate of delta: 1 - eps^2 = mu_2/K_d."""
    return math.sqrt(max(0.0, 1.0 - float(maxwell_pair_moments(delta)["mu2"])))


class ViscoelasticOperator(CollisionOperator):
    r"""The collision operator with the viscoelastic eps(g_n), as a polynomial in the reduced dissipation.

    exp(W(c_n)) I_delta[f, f](c_n) = sum_jk G(delta)[n, j, k] h_j h_k - (V h)_n h_n, with V the
    collision frequency (independent of eps) and G(delta) the polynomial interpolant of the gain
    tensors built at ``nodes`` Chebyshev points (first kind) of ``delta_range`` = (lo, hi); one
    node, or lo = hi, gives the constant operator at hi.  :meth:`set_dissipation` selects delta;
    :attr:`gain` is then G(delta) and :attr:`gain_slope` dG/ddelta, so that the inherited
    :meth:`collision` and :meth:`collision_jacobian` hold at that delta.  The grid (weight b,
    domain, nodes in c) is one for all delta: ``b`` None takes the tail weight of the
    Maxwell-equivalent constant eps at hi.  0 <= lo <= hi, d = 2, 3.
    """

    def __init__(self, dim: int, resolution: Resolution, delta_range: tuple, nodes: int = 1,
                 b: float | None = None):
        lo, hi = (float(v) for v in delta_range)
        if not 0.0 <= lo <= hi or not math.isfinite(hi):
            raise ParameterError(f"delta_range must satisfy 0 <= lo <= hi < inf, got {delta_range!r}")
        eps_top = maxwell_equivalent_restitution(hi)
        SpeedGrid.__init__(self, eps_top, dim, resolution, weight_exponent(eps_top, dim) if b is None else b)
        self.k = math.nan  # no single restitution factor
        self.frequency = self._frequency_matrix()
        self._interp = ChebyshevBasis(int(nodes), math.sqrt(hi - lo)) if nodes > 1 and hi > lo else None
        self._shift = lo
        self.deltas = np.array([hi]) if self._interp is None else lo + self._interp.x
        start = time.perf_counter()
        self.gains = np.stack([self._speed_dependent_gain(dl) for dl in self.deltas])
        #: wall seconds per gain tensor
        self.build_seconds = (time.perf_counter() - start) / self.deltas.size
        if self._interp is not None:
            flat = self._interp.derivative() @ self.gains.reshape(self.deltas.size, -1)
            self.slopes = flat.reshape(self.gains.shape)
        self.set_dissipation(hi)

    def set_dissipation(self, delta: float) -> None:
        """Select delta: gain = G(delta), gain_slope = dG/ddelta (zero for a constant operator)."""
        self.delta = float(delta)
        if self._interp is None:
            self.gain, self.gain_slope = self.gains[0], np.zeros_like(self.gains[0])
            return
        row = self._interp.matrix([self.delta - self._shift])[0]
        self.gain = np.tensordot(row, self.gains, axes=1)
        self.gain_slope = np.tensordot(row, self.slopes, axes=1)

    def _speed_dependent_gain(self, delta: float) -> np.ndarray:
        """G[n, j, k] at one delta: the push-forward gain of :class:`CollisionOperator` with eps(u)."""
        res, dim = self.res, self.dim
        gx, gw = gauss_legendre(res.radial)
        if dim == 3:  # mu in [-1, 1], the factor 2 pi of the average over e included
            ax, aw = panel_rule(np.array([-1.0, -0.4, -0.1, 0.0, 0.1, 0.4, 1.0]), res.angular)
            aw = 2 * np.pi * aw
        else:  # theta in [0, pi], the factor 2
            ax, aw = panel_rule(np.pi * np.array([0.0, 0.37, 0.47, 0.5, 0.53, 0.63, 1.0]), res.angular)
            aw = 2 * aw
        size = ax.size * (kern.T_OFFSETS.size + 16) * gx.size
        buffers = [np.empty(size) for _ in range(3)]
        marginal = self._marginal_matrix()
        scale = math.sqrt(delta / _C1)
        out = np.empty((self.basis.n,) * 3)
        for i, speed in enumerate(self.basis.c):
            m = kern.gain_points_speed_dependent(speed, scale, _PADE, dim, self.length, self.b, ax, aw, gx, gw,
                                                 kern.T_OFFSETS, kern.PRUNE, *buffers)
            c1sq, a2sq, wts = (buf[:m] for buf in buffers)
            out[i] = (self.basis.matrix(c1sq) * wts[:, None]).T @ self.basis.matrix(a2sq) @ marginal
        return out

    def collision_slope(self, h: np.ndarray) -> np.ndarray:
        """d collision(h) / d delta at the selected delta (only the gain depends on delta)."""
        return np.einsum("njk,j,k->n", self.gain_slope, h, h)


class ViscoelasticFlow(CoolingFlow):
    r"""The scaled cooling equation in s with the operator at delta = delta0 e^(lnT/10), and its Jacobian.

    State y = (h_1 .. h_N, ln T, tau, t); the first N + 2 rows are :class:`CoolingFlow`'s at the
    current delta, and dt/ds = 2 K_d e^(-lnT/2)/<nu> (t in units of 1/omega_M(T0)).  The
    Jacobian adds the ln T column of the delta-dependence, dR/dlnT = (delta/10) dR/ddelta, and
    the t row.
    """

    def __init__(self, op: ViscoelasticOperator, delta0: float):
        super().__init__(op)
        self.delta0 = float(delta0)
        self.clock = 2.0 * float(collision_prefactor(op.dim))

    def _select(self, y: np.ndarray) -> None:
        self.op.set_dissipation(self.delta0 * math.exp(0.1 * y[self.n]))

    def __call__(self, s: float, y: np.ndarray) -> np.ndarray:
        self._select(y)
        head = super().__call__(s, y[: self.n + 2])
        clock = self.clock * math.exp(-0.5 * y[self.n]) / self.frequency_mean(y[: self.n])
        return np.append(head, clock)

    def jacobian(self, s: float, y: np.ndarray) -> np.ndarray:
        """d (F / <nu>) / d y with the ln T column and the t row."""
        self._select(y)
        op, n = self.op, self.n
        h = y[:n]
        out = np.zeros((n + 3, n + 3))
        out[: n + 2, : n + 2] = super().jacobian(s, y[: n + 2])
        omega = self.frequency_mean(h)
        _lam, _kappa, span, ainv_m = self._multipliers(h, op.collision(h))
        d_rate = 0.1 * op.delta * op.collision_slope(h)
        d_mult = ainv_m @ d_rate
        out[:n, n] += (d_rate - span @ d_mult) / omega
        out[n, n] += -2.0 * d_mult[0] / omega
        clock = self.clock * math.exp(-0.5 * y[n]) / omega
        d_omega = self.m0 * (op.frequency @ h) + (self.m0 * h) @ op.frequency
        out[n + 2, :n] = -clock * d_omega / omega
        out[n + 2, n] = -0.5 * clock
        return out


def viscoelastic_operator_slopes(op: ViscoelasticOperator, h: np.ndarray, delta: float) -> dict:
    r"""{"a2": da2/ds, "lnT": d lnT/ds} of the discretised equation at h and delta (no time stepping).

    da2/ds = a2[dh/dtau] / <nu> (a2 is linear in f at fixed mass and <c^2>), d lnT/ds = -2 lambda/<nu>.
    """
    op.set_dissipation(delta)
    flow = CoolingFlow(op)
    dh, lam, _kappa, omega = flow.rate(h)
    norm = 8.0 / (op.dim * (op.dim + 2))  # 2! Gamma(d/2)/Gamma(2 + d/2)
    a2_rate = norm * float(op.moment_vector(lambda c: sonine_polynomial(2, c * c, op.dim)) @ dh)
    return {"a2": a2_rate / omega, "lnT": -2.0 * lam / omega}


def _run(op: ViscoelasticOperator, delta0: float, h0: np.ndarray, s_eval: np.ndarray, rtol: float):
    """(state at ``s_eval`` as columns, the flow) from y = (h0, 0, 0, 0) at s = 0, BDF."""
    flow = ViscoelasticFlow(op, delta0)
    y0 = np.concatenate([h0, np.zeros(3)])
    if s_eval[-1] <= 0.0:
        return np.repeat(y0[:, None], s_eval.size, axis=1), flow
    atol = np.full(y0.size, rtol)
    atol[: h0.size] = 1e-4 * rtol * np.max(np.abs(h0))  # h to rtol of its core size, as for constant eps
    sol = solve_ivp(flow, (0.0, float(s_eval[-1])), y0, method="BDF", t_eval=s_eval, rtol=rtol, atol=atol,
                    jac=flow.jacobian)
    if not sol.success:
        raise RuntimeError(f"viscoelastic transient integration failed: {sol.message}")
    return sol.y, flow


def _solve(op: ViscoelasticOperator, delta0: float, s_eval: np.ndarray, rtol: float) -> tuple[dict, float]:
    """The observables at ``s_eval`` (sorted) from a Maxwellian, and the run's wall seconds."""
    start = time.perf_counter()
    ys, flow = _run(op, delta0, maxwellian_start(op), s_eval, rtol)
    obs = _observables(op, ys)
    obs["t"] = ys[op.basis.n + 2].copy()
    obs["kappa_max"] = flow.kappa_max
    return obs, time.perf_counter() - start


def delta_range(delta0: float, dim: int, s_max: float, margin: float = 0.1) -> tuple:
    """(lo, delta0): the delta a run to ``s_max`` covers, lo from the first-Sonine ODEs
    (:func:`sonine.theory.viscoelastic.evolve_viscoelastic`, good to a few 1e-3 in delta) widened by
    ``margin`` of the width."""
    if delta0 == 0.0 or s_max <= 0.0:
        return delta0, delta0
    est = float(evolve_viscoelastic(delta0, dim, [s_max])["delta"][-1])
    return max(0.0, est - margin * (delta0 - est)), delta0


def solve_transient_viscoelastic(dissipation, dim: int, times_s, initial: str = "maxwellian",
                                 resolution: Resolution | None = None, *, delta_nodes: int = DELTA_NODES,
                                 rtol: float = TRANSIENT_RTOL, step_check: bool = True,
                                 refine_check: bool = False, node_check: bool = False) -> dict:
    r"""The exact free cooling of viscoelastic particles from a Maxwellian, at the collision counts ``times_s``.

    Solves d f/d tau = I_delta[f, f] - lambda (d f + c f'), lambda = mu_2/d (<c^2> = d/2, mass 1),
    d ln T/d tau = -2 lambda, with eps(g_n) the Pade form at the reduced dissipation
    delta = delta0 (T/T0)^(1/10) (:func:`sonine.theory.viscoelastic.viscoelastic_restitution`),
    c = v/sqrt(2T/m), s the collisions per particle (ds/dtau = <nu>), from
    f = exp(-c^2)/pi^(d/2) at s = 0 (ln T means ln(T/T0)).  The operator is interpolated in
    delta from ``delta_nodes`` Chebyshev nodes over the range the run covers (:func:`delta_range`);
    method of lines on the Chebyshev nodes in c, BDF in s.

    ``dissipation`` delta0 in [0, 1] at T0 (0: elastic); d = 2, 3; ``times_s`` >= 0 (any order);
    ``initial``: "maxwellian" (the only start); ``resolution`` None: :meth:`Resolution.default` at
    the Maxwell-equivalent constant eps of delta0.  Checks, each the largest change of
    (ln T, a2..a6) at every s: ``step_check`` rtol/10 (step_change), ``refine_check`` the refined
    grid (refinement_change), ``node_check`` delta_nodes + 2 (node_change); NaN when not run.

    Returns a dict of arrays over ``times_s``: s, t (units of 1/omega_M(T0)), tau, lnT, T, delta,
    a2..a10, step_change, refinement_change, node_change; and initial_slopes (da2/ds and
    d lnT/ds of the discretised equation at s = 0), dissipation, dim, seconds (one run),
    build_seconds (per gain tensor), delta_nodes (the nodes used), resolution, weight_b and
    kappa_max (the largest mass correction rate).

    Accuracy at delta0 = 0.1, d = 3, default resolution, to s = 20: the initial slopes equal the
    exact Maxwellian pair moments to 3e-10; (ln T, a2..a6) change by at most 5e-9 under the grid
    refinement, 4e-12 from 5 to 7 delta nodes (2e-7 from 3 to 5) and 8e-12 at rtol/10.  Cost:
    about 2-4 s per gain tensor (5 of them) and 5 s per run on one core.
    """
    d = check_dim(dim)
    delta0 = float(check_positive(dissipation, "dissipation", allow_zero=True))
    if delta0 > 1.0:
        raise ParameterError(f"dissipation (reduced dissipation delta0) must lie in [0, 1], got {dissipation!r}")
    if initial != "maxwellian":
        raise ParameterError(f"initial must be 'maxwellian', got {initial!r}")
    if int(delta_nodes) != delta_nodes or delta_nodes < 1:
        raise ParameterError(f"delta_nodes must be an integer >= 1, got {delta_nodes!r}")
    s = np.asarray(times_s, dtype=float).ravel()
    if s.size == 0 or not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ParameterError("times_s must be a non-empty list of finite collision counts >= 0")
    order = np.argsort(s, kind="stable")
    s_sorted = s[order]
    res = Resolution.default(d, maxwell_equivalent_restitution(delta0)) if resolution is None else resolution
    span = delta_range(delta0, d, float(s_sorted[-1]))
    op = ViscoelasticOperator(d, res, span, delta_nodes)
    obs, seconds = _solve(op, delta0, s_sorted, rtol)
    delta = delta0 * np.exp(0.1 * obs["lnT"])
    if np.any(delta < span[0] * (1 - 1e-9)):
        raise RuntimeError(f"delta left the interpolation range: {delta.min():.6g} < {span[0]:.6g}")
    nan = np.full(s.size, np.nan)
    step = largest_change(_solve(op, delta0, s_sorted, rtol / 10)[0], obs) if step_check else nan
    if refine_check:
        fine = ViscoelasticOperator(d, res.refined(), span, delta_nodes)
        refinement = largest_change(_solve(fine, delta0, s_sorted, rtol)[0], obs)
    else:
        refinement = nan
    if node_check:
        more = ViscoelasticOperator(d, res, span, delta_nodes + 2, b=op.b)
        nodes = largest_change(_solve(more, delta0, s_sorted, rtol)[0], obs)
    else:
        nodes = nan
    slopes = viscoelastic_operator_slopes(op, maxwellian_start(op), delta0)
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    out = {"s": s.copy()}
    for key in ("t", "tau", "lnT") + tuple(f"a{p}" for p in range(2, 11)):
        out[key] = obs[key][inverse]
    out.update(T=np.exp(out["lnT"]), delta=delta[inverse], step_change=step[inverse],
               refinement_change=refinement[inverse], node_change=nodes[inverse], initial_slopes=slopes,
               dissipation=delta0, dim=d, seconds=seconds, build_seconds=op.build_seconds,
               delta_nodes=op.deltas.copy(), resolution=res, weight_b=op.b, kappa_max=obs["kappa_max"])
    return out
