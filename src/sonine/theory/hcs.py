r"""The exact homogeneous cooling state: a deterministic solver of the scaled Boltzmann equation.

Equation (SPEC section 7; seed eq:fviaI, eq:mu2mup).  For the isotropic scaled
distribution f(c), c = v / sqrt(2T/m),

    lambda (d f + c f'(c)) = I[f, f](c) = Q+(c) - nu(c) f(c),    lambda = mu_2 / d,
    Int f d^dc = 1,   <c^2> = d/2,

with nu(c) = beta1 Int d^dc2 f(c2) |c - c2| (beta1 = pi in d = 3, 2 in d = 2)
and Q+ the gain term.  The left-hand side is the *scaling term* of the cooling
state (:func:`hcs_scaling_term`); a driven state replaces only that term and
reuses the collision operator (:class:`CollisionOperator`) unchanged.

Why not a Sonine expansion: f ~ B exp(-b c) makes Int f^2/phi diverge, so no
Maxwellian-weight Galerkin converges (SPEC section 7).  Here

    f(c) = exp(-W(c)) h(c^2),   W(c) = b (sqrt(c^2 + b^2/4) - b/2),

Gaussian in the core and exponential (rate b) in the tail; b is an estimate of
the tail exponent (eq:tail) with the linear a2, so h is smooth and O(1) out to
the end of the speed domain [0, L], L from W(L) = ``weight_cut``.  h is a
polynomial in x = c^2 given by its values at N Chebyshev points of [0, L^2]
(the even Chebyshev polynomials in c on [-L, L]); f = 0 beyond L.

Path 1 ("strong", the default) is collocation of the equation above at the N
nodes, every equation multiplied by exp(W(c_n)) so that an equation in the far
tail is O(1) (no cancellation against the core: every contribution to Q+(s) is
O(f(s)) or smaller).  Q+ is the push-forward integral of
:mod:`sonine.theory._hcs_kernels` (2-D, analytic integrand), so
exp(W) Q+(c_n) = sum_jk G[n, j, k] h_j h_k with a bilinear tensor G built once
per (eps, d, resolution).  nu is a linear functional of h (angular mean of
|c - c2|: (3 c>^2 + c<^2)/(3 c>) in d = 3, (2/pi)(c + c2) E(4 c c2/(c + c2)^2) in d = 2;
the quadrature is split at c2 = c).  The N + 2 conditions (N collocation
equations, mass, <c^2>) for the N + 1 unknowns (h, lambda) are consistent up to
the discretisation error (the mass moment of the equation vanishes identically
in the continuum); Newton's method solves them as least squares with mass and
<c^2> imposed exactly.  The least-squares residual is the ``residual`` reported.

Path 2 ("weak") is a Petrov-Galerkin form of the same equation (SPEC section 7,
weak form) with the test functions psi_i = exp(W/4) T_i(2 min(c^2/L^2, 1) - 1), i < N,
and the weak kernel K_psi(c1, c2) by the 2-D angular quadrature of
:func:`sonine.theory._hcs_kernels.weak_kernel_values` (the same form in d = 2 and 3; the
choices and their measured reasons: :class:`_WeakGalerkin`):

    -lambda Int F c psi' dc = 1/2 Omega_d Int Int F(c1) F(c2) K_psi(c1, c2) dc1 dc2,  F = Omega_d c^{d-1} f.

It shares only the representation of f with path 1 (different equations,
different collision integrals, different quadratures); the two agreeing is the
check of each discretisation.

Results (:class:`HCSSolution`) hold f on its nodes and as a callable, a_2..a_10
as moments of f, a_p = p! Gamma(d/2)/Gamma(p + d/2) Int S_p(c^2) f d^dc (not fitted),
mu_2 (from the weak kernel with psi = c^2 in closed form, :func:`cooling_rate_of`,
independent of lambda) and lambda, the
tail exponent b and prefactor B fitted on a stated window, the residual, the
largest change of a_2..a_6 under one refinement, a converged flag and the seconds.
A solve that does not converge, or whose refinement change exceeds the tolerance,
is marked ``converged = False``; no number is returned unmarked.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import ellipe, ellipk, gammaln

from sonine._validate import ParameterError, check_dim, check_positive
from sonine.theory import _hcs_kernels as kern
from sonine.theory.polynomials import sonine_polynomial
from sonine.theory.states import as_state

__all__ = [
    "Resolution",
    "HCSSolution",
    "CollisionOperator",
    "solve_hcs",
    "hcs_scaling_term",
    "laplacian_term",
    "scaling_terms",
    "weak_collisional_moments",
    "cooling_rate_of",
    "weight_exponent",
    "weak_resolution",
    "DEFAULT_TOLERANCE",
]

#: Default refinement tolerance on a_2..a_6: 1e-7 in d = 3, 1e-6 in d = 2 (issue 8).
DEFAULT_TOLERANCE = {3: 1e-7, 2: 1e-6}
_BETA1 = {3: math.pi, 2: 2.0}


def _omega(d: int) -> float:
    """Surface of the unit sphere S^{d-1}: 2 pi^{d/2} / Gamma(d/2)."""
    return 2.0 * math.pi ** (d / 2) / math.gamma(d / 2)


@dataclass(frozen=True)
class Resolution:
    """Discretisation of the solver; :meth:`refined` is the next finer one.

    nodes: Chebyshev nodes in c^2 (unknowns); radial, angular: Gauss-Legendre points per
    panel of the speed and angle quadratures; panel: width of the speed panels of the
    moment quadrature; weight_cut: W(L) at the end L of the speed domain (f ~ e^-W(L)).
    """

    nodes: int = 60
    radial: int = 12
    angular: int = 8
    panel: float = 0.5
    weight_cut: float = 75.0

    def __post_init__(self):
        for name in ("nodes", "radial", "angular"):
            value = getattr(self, name)
            if int(value) != value or value < 4:
                raise ParameterError(f"resolution {name} must be an integer >= 4, got {value!r}")
        check_positive(self.panel, "resolution panel")
        check_positive(self.weight_cut, "resolution weight_cut")

    def refined(self) -> "Resolution":
        """One refinement: 25 % more nodes, 4 more points per panel, a longer domain."""
        return Resolution(
            nodes=int(round(self.nodes * 1.25)), radial=self.radial + 4, angular=self.angular + 4,
            panel=self.panel * 0.8, weight_cut=self.weight_cut + 15.0,
        )

    @classmethod
    def default(cls, dim: int, eps: float = 1.0) -> "Resolution":
        """The default discretisation: in d = 3 60 nodes for eps >= 0.5 and 90 below (the
        refinement change at eps = 0.3 is 5e-6 with 60 and 5e-9 with 90); d = 2 needs more: 84,
        112 below 0.5 and 140 below 0.3 (at eps = 0.1 the change is 4.1e-6 with 112, 3.3e-7 with 140)."""
        small = float(eps) < 0.5
        if check_dim(dim) == 3:
            return cls(nodes=90 if small else 60)
        return cls(nodes=140 if float(eps) < 0.3 else 112 if small else 84)

    def key(self) -> str:
        return f"n{self.nodes}-r{self.radial}-a{self.angular}-p{self.panel:g}-w{self.weight_cut:g}"


def weight_exponent(eps: float, dim: int) -> float:
    """b of the weight W: (eq:tail) b = d beta1 / mu_2 with the mu_2 of the linear a2 (vNE); inf at eps = 1."""
    from sonine.theory.predictions import a2_van_noije_ernst, cooling_rate

    if eps >= 1.0:
        return math.inf
    a2 = float(a2_van_noije_ernst(eps, dim))
    return dim * _BETA1[dim] / float(cooling_rate(eps, dim, a2))


def _speed_at_weight(cut: float, b: float) -> float:
    """The speed L with W(L) = cut: sqrt(cut + cut^2/b^2)."""
    return math.sqrt(cut + (cut / b) ** 2) if math.isfinite(b) else math.sqrt(cut)


@functools.lru_cache(maxsize=64)
def _gauss(n: int):
    """Gauss-Legendre nodes and weights on [-1, 1] (cached, read-only)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def _panels(edges: np.ndarray, n: int):
    """Composite Gauss-Legendre nodes and weights on consecutive intervals ``edges``."""
    x, w = _gauss(n)
    lo, hi = edges[:-1, None], edges[1:, None]
    half = 0.5 * (hi - lo)
    return (0.5 * (hi + lo) + half * x).ravel(), (half * w).ravel()


def _graded_edges(start: float, stop: float, offsets) -> np.ndarray:
    pts = [start] + [start + o for o in offsets if start < start + o < stop] + [stop]
    return np.array(pts)


_GRADE = (1e-3, 1e-2, 0.05, 0.15, 0.4, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)


class _Basis:
    """h as a polynomial in x = c^2 on [0, X] from its values at Chebyshev points (first kind)."""

    def __init__(self, n: int, length: float):
        self.n, self.length, self.X = n, length, length * length
        theta = (2 * np.arange(n) + 1) * np.pi / (2 * n)
        self.x = self.X * (1 + np.cos(theta)) / 2
        self.c = np.sqrt(self.x)
        self.bw = np.where(np.arange(n) % 2 == 0, 1.0, -1.0) * np.sin(theta)

    def matrix(self, y) -> np.ndarray:
        """Barycentric interpolation matrix P with h(y) = P @ h_nodes (y in x units)."""
        y = np.ascontiguousarray(y, dtype=float).ravel()
        p = np.empty((y.size, self.n))
        kern.barycentric_matrix(self.x, self.bw, y, p)
        return p

    def values(self, h, y) -> np.ndarray:
        """h(y) = P @ h without forming P."""
        y = np.ascontiguousarray(y, dtype=float).ravel()
        out = np.empty(y.size)
        kern.barycentric_values(self.x, self.bw, np.ascontiguousarray(h, dtype=float), y, out)
        return out

    def derivative(self) -> np.ndarray:
        """dh/dx at the nodes: D @ h (barycentric differentiation matrix)."""
        x, bw = self.x, self.bw
        diff = x[:, None] - x[None, :]
        np.fill_diagonal(diff, 1.0)
        d = (bw[None, :] / bw[:, None]) / diff
        np.fill_diagonal(d, 0.0)
        np.fill_diagonal(d, -d.sum(axis=1))
        return d


def _w(c, b):
    c = np.asarray(c, dtype=float)
    if not math.isfinite(b):
        return c * c
    beta = 0.5 * b
    return b * c * c / (np.sqrt(c * c + beta * beta) + beta)


def _cw_prime(c, b):
    """c W'(c)."""
    c = np.asarray(c, dtype=float)
    if not math.isfinite(b):
        return 2 * c * c
    return b * c * c / np.sqrt(c * c + 0.25 * b * b)


class CollisionOperator:
    r"""The discretised collision operator at one (eps, d, resolution), on the nodes of h.

    exp(W(c_n)) I[f, f] at c = c_n = sum_jk G[n, j, k] h_j h_k - (V h)_n h_n, with G the gain
    tensor (push-forward form) and V the collision frequency nu(c_n) = (V h)_n.  Moments:
    Int psi f d^dc = moment_vector(psi) @ h.  This object knows nothing of the scaling
    term, so a driven state (SPEC section 8) can reuse it with another left-hand side.
    """

    def __init__(self, eps: float, dim: int, resolution: Resolution, b: float | None = None):
        self.eps, self.dim, self.res = float(eps), int(dim), resolution
        self.b = weight_exponent(self.eps, self.dim) if b is None else float(b)
        self.length = _speed_at_weight(resolution.weight_cut, self.b)
        self.basis = _Basis(resolution.nodes, self.length)
        n_panels = max(1, int(math.ceil(self.length / resolution.panel)))
        self.qc, self.qw = _panels(np.linspace(0.0, self.length, n_panels + 1), resolution.radial)
        self._moment_rows = self.basis.matrix(self.qc**2) * (
            (_omega(self.dim) * self.qw * self.qc ** (self.dim - 1) * np.exp(-_w(self.qc, self.b)))[:, None]
        )
        self.gain = self._gain_tensor()
        self.frequency = self._frequency_matrix()

    # --- linear functionals -------------------------------------------------
    def moment_vector(self, psi) -> np.ndarray:
        """m with Int psi(c) f(c) d^dc = m @ h (composite Gauss-Legendre on [0, L])."""
        return np.asarray(psi(self.qc), dtype=float) @ self._moment_rows

    def _marginal_matrix(self) -> np.ndarray:
        """R with r_m = exp(W(c_m)) g(c_m) = (R h)_m, g the marginal of f along e."""
        b, L, d = self.b, self.length, self.dim
        rows = []
        for cm in self.basis.c:
            if d == 3:  # g(a) = 2 pi Int_a^L c f(c) dc
                q, w = _panels(_graded_edges(cm, L, _GRADE[3:]), self.res.radial)
                vals = 2 * np.pi * w * q * np.exp(_w(cm, b) - _w(q, b))
                rows.append(vals @ self.basis.matrix(q**2))
            else:  # g(a) = 2 Int_0^sqrt(L^2-a^2) f(sqrt(a^2 + r^2)) dr
                top = math.sqrt(max(L * L - cm * cm, 0.0))
                q, w = _panels(_graded_edges(0.0, top, _GRADE[3:]), self.res.radial)
                cc = np.sqrt(cm * cm + q * q)
                vals = 2 * w * np.exp(_w(cm, b) - _w(cc, b))
                rows.append(vals @ self.basis.matrix(cc**2))
        return np.array(rows)

    def _frequency_matrix(self) -> np.ndarray:
        """V with nu(c_n) = (V h)_n, nu(c) = beta1 Omega Int c2^{d-1} f(c2) <|c - c2|> dc2."""
        b, L, d = self.b, self.length, self.dim
        pref = _BETA1[d] * _omega(d)
        rows = []
        for cn in self.basis.c:
            left = cn - _graded_edges(0.0, cn, _GRADE)[::-1]
            right = _graded_edges(cn, L, _GRADE)
            q, w = _panels(np.concatenate([left[:-1], right]), self.res.radial)
            big, small = np.maximum(q, cn), np.minimum(q, cn)
            if d == 3:
                mean = (3 * big**2 + small**2) / (3 * big)
            else:
                m = np.where(big > 0, 4 * big * small / (big + small) ** 2, 0.0)
                mean = 2 / np.pi * (big + small) * ellipe(m)
            vals = pref * w * q ** (d - 1) * np.exp(-_w(q, b)) * mean
            rows.append(vals @ self.basis.matrix(q**2))
        return np.array(rows)

    def _gain_tensor(self) -> np.ndarray:
        """G[n, j, k]: exp(W(c_n)) Q+(c_n) = sum_jk G[n, j, k] h_j h_k (push-forward form)."""
        d, res = self.dim, self.res
        gx, gw = _gauss(res.radial)
        if d == 3:
            ang_edges = np.array([-1.0, -0.4, -0.1, 0.0, 0.1, 0.4, 1.0])
            ax, aw = _panels(ang_edges, res.angular)
            aw = aw * 2 * np.pi
        else:
            ang_edges = np.pi * np.array([0.0, 0.37, 0.47, 0.5, 0.53, 0.63, 1.0])
            ax, aw = _panels(ang_edges, res.angular)
            aw = aw * 2
        cap = ax.size * (kern._T_OFFSETS.size + 2) * gx.size
        c1sq, a2sq, wts = np.empty(cap), np.empty(cap), np.empty(cap)
        marg = self._marginal_matrix()
        n = self.basis.n
        gain = np.empty((n, n, n))
        for i, s in enumerate(self.basis.c):
            m = kern.gain_points(s, self.eps, d, self.length, self.b, ax, aw, gx, gw,
                                 kern._T_OFFSETS, kern._PRUNE, c1sq, a2sq, wts)
            left = self.basis.matrix(c1sq[:m]) * wts[:m, None]
            right = self.basis.matrix(a2sq[:m])
            gain[i] = (left.T @ right) @ marg
        return gain

    # --- evaluation ----------------------------------------------------------
    def collision(self, h: np.ndarray) -> np.ndarray:
        """exp(W(c_n)) I[f, f] at c = c_n at the nodes."""
        return np.einsum("njk,j,k->n", self.gain, h, h) - (self.frequency @ h) * h

    def collision_jacobian(self, h: np.ndarray) -> np.ndarray:
        gh = np.einsum("njk,k->nj", self.gain, h) + np.einsum("njk,j->nk", self.gain, h)
        return gh - np.diag(self.frequency @ h) - self.frequency * h[:, None]


def hcs_scaling_term(op: CollisionOperator) -> np.ndarray:
    r"""The HCS scaling term as a matrix S: exp(W) (d f + c f')(c_n) = (S h)_n.

    The cooling state's equation is lambda S h = exp(W) I[f, f] (SPEC section 7); a
    driven state (SPEC section 8) replaces this term and keeps :class:`CollisionOperator`.
    """
    c = op.basis.c
    return np.diag(op.dim - _cw_prime(c, op.b)) + (2 * c * c)[:, None] * op.basis.derivative()


def laplacian_term(op: CollisionOperator) -> np.ndarray:
    r"""The diffusion term as a matrix L: exp(W) nabla_c^2 f (c_n) = (L h)_n, f = exp(-W) h(c^2).

    For an isotropic f(c) = g(x), x = c^2: nabla^2 f = 4 x g'' + 2 d g'.  With g = exp(-w) h,
    w(x) = W(sqrt x):  exp(W) nabla^2 f = 4 x (h'' - 2 w' h' + (w'^2 - w'') h) + 2 d (h' - w' h),
    w' = b / (2 sqrt(x + b^2/4)), w'' = -b / (4 (x + b^2/4)^(3/2)) (w = x where b is infinite, eps = 1).
    h' and h'' are the exact derivatives of the interpolating polynomial (D and D @ D).
    """
    x, b, d = op.basis.x, op.b, op.dim
    if math.isfinite(b):
        shifted = x + 0.25 * b * b
        wp = b / (2.0 * np.sqrt(shifted))
        wpp = -b / (4.0 * shifted**1.5)
    else:
        wp, wpp = np.ones_like(x), np.zeros_like(x)
    dx = op.basis.derivative()
    return (4.0 * x[:, None] * (dx @ dx - 2.0 * wp[:, None] * dx) + np.diag(4.0 * x * (wp * wp - wpp))
            + 2.0 * d * (dx - np.diag(wp)))


def scaling_terms(op: CollisionOperator, state) -> tuple[np.ndarray, np.ndarray | None]:
    r"""(A, B) of a state's scaled equation (lambda A + B) h = exp(W) I[f, f], lambda = mu_2/d (SPEC section 8).

    The steady scaled equation of the thermostat family is
    I[f, f] = -gamma* nabla.(c f) - (xi*^2/2) nabla^2 f with xi*^2 = gamma* + lambda
    (its moments are (S8), :func:`sonine.theory.states.moment_closure`).  With S of
    :func:`hcs_scaling_term` (exp(W) nabla.(c f)) and L of :func:`laplacian_term`:
    hcs (the Gaussian thermostat: gamma* = -lambda, xi = 0) A = S; white noise
    (gamma* = 0) A = -L/2; fokker-planck (gamma* = G) A = -L/2, B = -G (S + L/2).
    B is None where it vanishes (so the cooling state's arithmetic is lambda (S h), as always).
    The collision operator is the same for every state.
    """
    st = as_state(state)
    if st.is_hcs:
        return hcs_scaling_term(op), None
    half_lap = 0.5 * laplacian_term(op)
    return -half_lap, (-st.gamma * (hcs_scaling_term(op) + half_lap) if st.gamma else None)


@dataclass(frozen=True)
class HCSSolution:
    """The exact scaled HCS at one (eps, d).

    Attributes: eps, dim; c, f: the speed nodes and f there; coefficients: {p: a_p}, p = 2..10
    (moments of f); mu2 (weak kernel, psi = c^2) and lam (the eigenvalue lambda of the scaling
    term, = mu2/d up to the residual); tail_b, tail_prefactor, tail_window: fit of
    ln f = ln B - b c on the window (None where the domain holds no asymptotic tail);
    residual: max |scaled equation| of the least-squares solution; refinement_change: max
    |change of a_2..a_6| under :meth:`Resolution.refined`; converged; seconds (wall);
    resolution; weight_b, length: the weight exponent and the end of the domain.
    """

    eps: float
    dim: int
    c: np.ndarray
    f: np.ndarray
    h: np.ndarray
    coefficients: dict
    mu2: float
    lam: float
    tail_b: float | None
    tail_prefactor: float | None
    tail_window: tuple | None
    residual: float
    refinement_change: float
    converged: bool
    seconds: float
    resolution: Resolution
    weight_b: float
    length: float
    message: str = ""
    moments: dict = field(default_factory=dict)
    newton_converged: bool = True
    #: the homogeneous state (:data:`sonine.theory.states.STATES`) and its friction (fokker-planck only)
    state: str = "hcs"
    friction: float | None = None
    #: white noise: A of a fit ln f = ln B - A c^(3/2) (:func:`_tail_fit_driven`); None otherwise
    tail_A: float | None = None

    def with_tolerance(self, tolerance: float) -> "HCSSolution":
        """The same solution judged against another refinement tolerance."""
        ok = bool(self.newton_converged and np.isfinite(self.refinement_change)
                  and self.refinement_change <= tolerance)
        msg = "" if ok else ("Newton did not converge" if not self.newton_converged
                             else f"refinement change {self.refinement_change:.2e} > {tolerance:.1e}")
        return replace(self, converged=ok, message=msg)

    @property
    def lambda_(self) -> float:
        return self.mu2 / self.dim

    def a(self, p: int) -> float:
        return self.coefficients[p]

    def __call__(self, c) -> np.ndarray:
        """f(c) (zero beyond the domain end)."""
        return _evaluate_f(self.h, self.resolution.nodes, self.length, self.weight_b, c)

    def as_dict(self) -> dict:
        """The JSON row of ``sonine solve`` (issue 8 keys)."""
        row = {"eps": self.eps, "dim": self.dim}
        for p in range(2, 11):
            row[f"a{p}"] = self.coefficients[p]
        row.update(mu2=self.mu2, tail_b=self.tail_b, tail_prefactor=self.tail_prefactor,
                   residual=self.residual, refinement_change=self.refinement_change,
                   converged=bool(self.converged), seconds=self.seconds)
        if self.state != "hcs":  # a driven row: the same keys, plus its state (as in `sonine theory`)
            row.update(state=self.state, friction=self.friction, tail_A=self.tail_A)
        return row


def _evaluate_f(h, n, length, b, c):
    c = np.asarray(c, dtype=float)
    basis = _Basis(n, length)
    flat = c.ravel()
    inside = np.abs(flat) <= length
    out = np.zeros(flat.shape)
    if inside.any():
        ci = flat[inside]
        out[inside] = np.exp(-_w(ci, b)) * basis.values(h, ci * ci)
    return out.reshape(c.shape)


# --- Newton's method -------------------------------------------------------------------

def _newton(op: CollisionOperator, h0: np.ndarray, lam0: float, maxiter: int = 40, state=None):
    """Least-squares Newton on (h, lambda) with mass and <c^2> imposed exactly; the state's
    scaling term from :func:`scaling_terms` (None: the cooling state).

    A driven state has a second-order (diffusion) term, so one more condition is imposed:
    f = 0 at the end L of the domain, where the true f ~ exp(-A c^(3/2)) is far below
    exp(-W(L)); without it the least-squares problem keeps a direction, confined to the far
    tail, along which Newton does not settle.
    """
    st = as_state(state)
    d = op.dim
    lin_a, lin_b = scaling_terms(op, st)
    rows = [op.moment_vector(lambda c: np.ones_like(c)), op.moment_vector(lambda c: c * c)]
    target = [1.0, d / 2]
    if not st.is_hcs:
        rows.append(op.basis.matrix(np.array([op.basis.X]))[0])
        target.append(0.0)
    drive = 0.0 if st.is_hcs else abs(st.gamma) * d  # the friction's share of the row scale
    cons, target = np.array(rows), np.array(target)
    C = np.hstack([cons, np.zeros((cons.shape[0], 1))])
    q, _r = np.linalg.qr(C.T, mode="complete")
    null = q[:, cons.shape[0]:]
    pinv = np.linalg.pinv(C)

    def residual(h, lam):
        scale = 1.0 / (1.0 + np.abs(op.frequency @ h) + abs(lam) * d + drive)
        lhs = lam * (lin_a @ h) if lin_b is None else lam * (lin_a @ h) + lin_b @ h
        return (lhs - op.collision(h)) * scale, scale

    def jacobian(h, lam, scale):
        dh = lam * lin_a - op.collision_jacobian(h) if lin_b is None else lam * lin_a + lin_b - op.collision_jacobian(h)
        return np.hstack([dh * scale[:, None], ((lin_a @ h) * scale)[:, None]])

    h, lam = h0.copy(), float(lam0)
    history = []
    for it in range(maxiter):
        r, scale = residual(h, lam)
        jac = jacobian(h, lam, scale)
        z = np.concatenate([h, [lam]])
        dp = pinv @ (target - C @ z)
        y, *_ = np.linalg.lstsq(jac @ null, -(r + jac @ dp), rcond=None)
        step = dp + null @ y
        h, lam = h + step[:-1], lam + step[-1]
        size = float(np.max(np.abs(step[:-1])) / max(1.0, np.max(np.abs(h))))
        history.append(size)
        if not np.all(np.isfinite(h)):
            break
        if size < 1e-13 or (it > 3 and size < 1e-11 and history[-2] < 1e-9):
            break
    r, _scale = residual(h, lam)
    ok = bool(np.all(np.isfinite(h)) and history and history[-1] < 1e-9)
    return h, lam, float(np.max(np.abs(r))), ok, len(history)


def _predict(prev: HCSSolution | None, op: CollisionOperator):
    """Initial (h, lambda) at op's nodes from a neighbouring solution (or the Maxwellian)."""
    c = op.basis.c
    d = op.dim
    if prev is None:
        return np.exp(_w(c, op.b) - c * c) / math.pi ** (d / 2), 0.0
    cc = np.minimum(c, prev.length)
    base = _Basis(prev.resolution.nodes, prev.length).matrix(cc * cc) @ prev.h
    # f_prev(c) exp(W_new(c)); beyond the old domain continue h_prev's end value along W_prev
    h = base * np.exp(_w(c, op.b) - _w(c, prev.weight_b))
    lam = prev.lam * (1 - op.eps**2) / max(1 - prev.eps**2, 1e-300) if prev.eps < 1 else 0.0
    if prev.eps >= 1.0:
        from sonine.theory.predictions import cooling_rate

        lam = float(cooling_rate(op.eps, d)) / d
    return h, lam


# --- diagnostics ---------------------------------------------------------------------------

def _coefficients(op: CollisionOperator, h: np.ndarray) -> tuple[dict, dict]:
    d = op.dim
    coeffs, moments = {}, {}
    for p in range(2, 11):
        norm = math.exp(gammaln(p + 1) + gammaln(d / 2) - gammaln(p + d / 2))
        coeffs[p] = float(norm * (op.moment_vector(lambda c, p=p: sonine_polynomial(p, c * c, d)) @ h))
    for p in range(0, 21, 2):
        moments[p] = float(op.moment_vector(lambda c, p=p: c**p) @ h)
    return coeffs, moments


def _quadrature_pairs(length: float, b: float, radial: int, panel: float, half: bool = False):
    """Speed pairs (c1, c2, weight) for Int Int dc1 dc2, c2 split at c1 (K is not smooth there).

    ``half``: for an integrand symmetric in (c1, c2), only the pairs with c2 in c1's own panel
    (split at c1) and, with weight doubled, those with c2 in a later panel.  The pairs left out
    are exactly the mirror images (c2, c1) of the doubled ones: a panel that does not hold c1 is
    not split, so its nodes are the outer nodes themselves.
    """
    n_panels = max(1, int(math.ceil(length / panel)))
    edges = np.linspace(0.0, length, n_panels + 1)
    q1, w1 = _panels(edges, radial)
    c1s, c2s, ws = [], [], []
    for idx, (a, wa) in enumerate(zip(q1, w1)):
        if half:
            p = idx // radial
            own, wown = _panels(np.array([edges[p], a, edges[p + 1]]), radial)
            later, wlater = _panels(edges[p + 1:], radial) if p + 1 < n_panels else (np.empty(0), np.empty(0))
            q2, w2 = np.concatenate([own, later]), np.concatenate([wown, 2.0 * wlater])
        else:
            inner = np.unique(np.concatenate([edges, [a]]))
            q2, w2 = _panels(inner, radial)
        c1s.append(np.full(q2.size, a))
        c2s.append(q2)
        ws.append(wa * w2)
    return np.concatenate(c1s), np.concatenate(c2s), np.concatenate(ws)


def weak_collisional_moments(f, eps: float, dim: int, powers=(2, 4, 6, 8), length: float = 8.0,
                             radial: int = 16, panel: float = 0.5, angular: int = 16) -> np.ndarray:
    r"""mu_p = -1/2 Omega_d Int Int F(c1) F(c2) K_{c^p}(c1, c2) dc1 dc2 for an isotropic f (SPEC section 7).

    ``f``: a callable f(c) on [0, ``length``] (zero beyond), normalised as a density in d^dc.
    K_psi is the weak kernel (exact 1-D u-reduction in d = 3; 2-D angular quadrature in
    d = 2), the (c1, c2) quadrature is split at c1 = c2.  Even p only.  This evaluator is
    independent of the gain tensor used by the solver.
    """
    d = check_dim(dim)
    pw = np.asarray(powers, dtype=float)
    if pw.ndim != 1 or np.any(pw % 2) or np.any(pw < 0) or np.any(np.diff(pw) <= 0):
        raise ParameterError("powers (moment orders p) must be ascending even integers >= 0")
    c1, c2, w = _quadrature_pairs(length, 0.0, radial, panel)
    om = _omega(d)
    F1 = om * c1 ** (d - 1) * f(c1)
    F2 = om * c2 ** (d - 1) * f(c2)
    out = np.empty((c1.size, pw.size))
    gx, gw = _gauss(max(angular, int(pw.max()) // 2 + 3) if d == 3 else angular)
    if d == 3:
        kern.weak_moment_kernel_d3(c1, c2, float(eps), pw, gx, gw, out)
    else:
        kern.weak_kernel_values(c1, c2, float(eps), d, 0, 0.0, pw, 0.0, gx, gw, out)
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
    2/(3 pi) (d = 2), and mu_2 = -1/2 Omega_d Int Int F(c1) F(c2) K dc1 dc2 (SPEC section 7, weak form;
    the (c1, c2) quadrature split at c1 = c2).  Independent of lambda and of the gain tensor.
    """
    d = check_dim(dim)
    c1, c2, w = _quadrature_pairs(length, 0.0, radial, panel)
    om = _omega(d)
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


def _tail_fit(op: CollisionOperator, h: np.ndarray):
    """Fit ln f = ln B - b c on a window well inside the domain (clear of the truncation at L).

    The window is [c_hi - 4, c_hi], c_hi = L - 12/b; it must start beyond b/2 (where W turns
    exponential) or no tail is reported.
    """
    b = op.b
    if not math.isfinite(b):
        return None, None, None
    c_hi = op.length - 12.0 / b
    c_lo = c_hi - 4.0
    if c_lo < max(b / 2, 3.0):
        return None, None, None
    c = np.linspace(c_lo, c_hi, 41)
    f = _evaluate_f(h, op.basis.n, op.length, b, c)
    if np.any(f <= 0):
        return None, None, None
    slope, intercept = np.polyfit(c, np.log(f), 1)
    return float(-slope), float(math.exp(intercept)), (float(c_lo), float(c_hi))


# --- the solver ------------------------------------------------------------------------------

def _tail_fit_driven(op: CollisionOperator, h: np.ndarray):
    """White noise: fit ln f = ln B - A c^(3/2) (SPEC section 8) on the last 3 units of speed where
    h is still above 1e-8 of its largest value (beyond, the values carry no relative precision);
    the window must start at c >= 3 or no tail is reported.  Returns (A, window)."""
    c = np.linspace(0.0, op.length, 801)
    hv = op.basis.values(h, c * c)
    keep = np.nonzero(hv >= 1e-8 * np.max(np.abs(hv)))[0]
    c_hi = float(c[keep[-1]]) if keep.size else 0.0
    c_lo = c_hi - 3.0
    if c_lo < 3.0:
        return None, None
    cw = np.linspace(c_lo, c_hi, 41)
    f = _evaluate_f(h, op.basis.n, op.length, op.b, cw)
    if np.any(f <= 0):
        return None, None
    slope, _intercept = np.polyfit(cw**1.5, np.log(f), 1)
    return float(-slope), (c_lo, c_hi)


def _solve_one(eps: float, dim: int, res: Resolution, prev: HCSSolution | None, b: float | None = None,
               state=None):
    op = CollisionOperator(eps, dim, res, b=b)
    h0, lam0 = _predict(prev, op)
    if eps >= 1.0:  # the Maxwellian, exactly, in every state (the truncated equation is not used)
        h, lam, resid, ok = h0, 0.0, 0.0, True
    else:
        h, lam, resid, ok, _ = _newton(op, h0, lam0, state=state)
    return op, h, lam, resid, ok


def _finish(op, h, lam, resid, ok, change, tol, seconds, res, with_mu2: bool = True, state=None) -> HCSSolution:
    coeffs, moments = _coefficients(op, h)
    if op.eps >= 1.0 or not with_mu2:  # mu2 = 0 at eps = 1; skipped for intermediate solutions
        mu2 = 0.0
    else:
        f = lambda c: _evaluate_f(h, op.basis.n, op.length, op.b, c)  # noqa: E731
        # beyond W = 50 the pairs add < 1e-18 to mu_2
        top = min(op.length, _speed_at_weight(50.0, op.b))
        mu2 = cooling_rate_of(f, op.eps, op.dim, top, radial=res.radial, panel=res.panel)
    state = as_state(state)
    tail_a = None
    if not state.is_hcs:  # no exponential tail: white noise has exp(-A c^(3/2)), the bath a Gaussian-like one
        tb = tB = None
        tail_a, win = _tail_fit_driven(op, h) if state.name == "white-noise" else (None, None)
    else:
        tb, tB, win = _tail_fit(op, h)
    converged = bool(ok and np.isfinite(change) and change <= tol)
    msg = "" if converged else ("Newton did not converge" if not ok else f"refinement change {change:.2e} > {tol:.1e}")
    return HCSSolution(
        eps=op.eps, dim=op.dim, c=op.basis.c.copy(), f=np.exp(-_w(op.basis.c, op.b)) * h, h=h,
        coefficients=coeffs, mu2=mu2, lam=float(lam), tail_b=tb, tail_prefactor=tB, tail_window=win,
        residual=resid, refinement_change=float(change), converged=converged, seconds=seconds,
        resolution=res, weight_b=op.b, length=op.length, message=msg, moments=moments,
        newton_converged=bool(ok), state=state.name, friction=state.friction, tail_A=tail_a,
    )


def solve_hcs(restitution, dim: int = 3, *, resolution: Resolution | None = None,
              tolerance: float | None = None, max_step: float = 0.1, refine: bool = True,
              progress=None, state=None, friction=None) -> list[HCSSolution]:
    r"""The exact scaled HCS f(c) for each eps in ``restitution`` (path 1, strong collocation).

    ``state``, ``friction`` (:func:`sonine.theory.states.as_state`): the steady scaled state of
    white noise or of the Fokker-Planck bath instead (SPEC section 8): the scaling term is
    that of :func:`scaling_terms`, the collision operator and everything else the same.  Path 2
    (:func:`solve_hcs_weak`) is the cooling state's only.

    Vectorised over eps with continuation: the values are solved from eps = 1 (the
    Maxwellian, exact) downwards, each Newton iteration started from the solution at the
    previous eps (steps of at most ``max_step``; intermediate points are solved as needed).
    With ``refine`` every eps is solved again at ``resolution.refined()`` and the largest
    change of a_2..a_6 is the reported error estimate (the refined solution is returned).
    ``tolerance`` (default 1e-7 in d = 3, 1e-6 in d = 2) bounds it; a solve above it, or one
    whose Newton iteration failed, has ``converged = False``.  eps in (0, 1], d = 2, 3.
    ``resolution`` None: :meth:`Resolution.default` at each eps.
    ``progress``: optional callable called with each finished solution.
    Returns the solutions in the order of ``restitution``.
    """
    from sonine._validate import check_restitution

    st = as_state(state, friction)
    d = check_dim(dim)
    eps = np.atleast_1d(np.asarray(restitution, dtype=float))
    if eps.ndim != 1 or eps.size == 0:
        raise ParameterError("eps must be a value or a non-empty one-dimensional list in (0, 1]")
    for e in eps:
        check_restitution(e)
    tol = DEFAULT_TOLERANCE[d] if tolerance is None else check_positive(tolerance, "tolerance")

    def res_for(e: float) -> Resolution:
        return Resolution.default(d, e) if resolution is None else resolution
    targets = sorted(set(float(e) for e in eps), reverse=True)
    path = []
    last = 1.0
    for t in targets:
        while last - t > max_step + 1e-12:
            last = last - max_step
            path.append((last, False))
        path.append((t, True))
        last = t
    done: dict[float, HCSSolution] = {}
    prev_c = prev_f = None
    for e, wanted in path:
        start = time.perf_counter()
        res = res_for(e)
        fine = res.refined() if refine else res
        op, h, lam, resid, ok = _solve_one(e, d, res, prev_c, state=st)
        coarse = _finish(op, h, lam, resid, ok, 0.0, math.inf, 0.0, res, with_mu2=not (wanted and refine), state=st)
        if not wanted:
            prev_c = coarse
            continue
        if refine:
            opf, hf, lamf, residf, okf = _solve_one(e, d, fine, prev_f if prev_f is not None else coarse, state=st)
            if not okf:  # the coarse solution is the better start
                opf, hf, lamf, residf, okf = _solve_one(e, d, fine, coarse, state=st)
            finec, _ = _coefficients(opf, hf)
            change = max(abs(finec[p] - coarse.coefficients[p]) for p in range(2, 7))
            sol = _finish(opf, hf, lamf, residf, ok and okf, change, tol, time.perf_counter() - start, fine,
                          state=st)
            prev_f = sol
        else:
            sol = replace(coarse, seconds=time.perf_counter() - start, converged=ok, refinement_change=math.nan,
                          message="" if ok else "Newton did not converge")
        prev_c = coarse
        done[e] = sol
        if progress is not None:
            progress(sol)
    return [done[float(e)] for e in eps]


# --- path 2: weak (Petrov-Galerkin) form -------------------------------------------------------

class _WeakGalerkin:
    r"""Path 2: -lambda Int F c psi_i' dc = 1/2 Omega Int Int F1 F2 K_{psi_i} (SPEC section 7, weak form).

    Tests psi_i(c) = exp(theta W(c)) T_i(min(c^2 / L^2, 1) * 2 - 1), i = 0..N-1, theta = 1/4 (d = 2
    and 3), K_psi by the 2-D angular rule of :func:`_hcs_kernels.weak_kernel_values`, and Newton
    steps in h.  Why (d = 2 measured at eps = 0.5 with 84 nodes unless said; ``residual``: max
    |equation|):

    - Chebyshev on the trial interval [0, L^2], not on [0, 2 L^2]: on half its interval that basis
      is conditioned like (1 + sqrt 2)^(2N); the Jacobian had numerical rank 27 of 83, so Newton
      only refined its start (from the Maxwellian it did not converge; a2 off by 0.27).  Beyond
      L the tests are held at T_i(1) = 1: only pairs with c1^2 + c2^2 > L^2 see it, and they
      add < exp(-(1 - theta) W(L)) to an equation.
    - N tests for the N - 1 unknowns left by mass and <c^2>: for theta > 0 the span nearly holds
      psi = 1, whose equation is 0 = 0, so N - 1 tests leave one direction undetermined (40 nodes:
      a2 moved by 1.3e-9 with the start; d = 3, 56 nodes, eps = 0.1: a2..a6 by up to 1.1e-10 with
      N - 1, 3e-11 with N); the N equations are solved as least squares.
    - theta = 1/4: the least-squares residual is the truncation of f at L seen by the tests,
      ~ exp(-(1 - theta) W(L)) (40 nodes, theta = 1/2: 6.1e-8, 4.4e-10, 3.1e-12 for W(L) = 35, 45,
      55, so the flag's 1e-10 could not be met at the default W(L) = 45; theta = 1/4: 5.6e-15,
      1.7e-14 at eps = 0.1; d = 3 at eps = 0.1, 56 nodes: theta = 1/2 2.9e-8, theta = 1/4 3.8e-13);
      theta = 0 weighs the tail so weakly that a6 at eps = 0.1 moved by 1.6e-6 with the start
      (path 1's solution or the Maxwellian; d = 3: 2.2e-7); theta = 1/4: a2 by 5e-12, and with
      the default 72 nodes a2..a6 by at most 1.6e-11 (d = 3, default 56 nodes: 3e-11).
    - d = 3 used to take polynomial tests T_i(c^2/L^2 - 1) on [0, 2 L^2], N - 1 of them, with
      K_psi exact by the 1-D u-reduction, and Newton steps in z = exp(W) h: from the Maxwellian at
      eps = 0.5 Newton stopped 2.5e-4 away in a2 (residual 1.2e-8, converged False).  The
      angular rule is not exact for the polynomial part of the tests; its points per panel
      (``Resolution.angular``) matter: d = 3, eps = 0.5, 56 nodes, path 2 - path 1 in a2 with
      12, 16, 20, 24, 32 points: -7.9e-7, -1.30e-8, -5.06e-9, -5.02e-9, -5.02e-9 (eps = 0.1:
      +5.9e-9 with 16, +1.23e-8 with 20, 24 and 32).

    K_psi is symmetric in (c1, c2), so only half the pairs are evaluated.  The angular rule is
    symmetric to round-off in d = 2 (max |K(a, b) - K(b, a)| e^-(1-theta)(W_a+W_b) < 2e-16 on 200
    random pairs at eps = 0.1, 0.5, 0.9, where max |K| e^-(1-theta)(W_a+W_b) is 0.3-0.5); in d = 3,
    with 20 points, only to its quadrature error (1e-9, 5e-8, 6e-6 on ~300 random pairs at eps =
    0.1, 0.5, 0.9), and half against all pairs moves a2..a6 by at most
    1.2e-10 (eps = 0.5) and 6e-12 (eps = 0.9).

    Trial space as path 1 (h at the Chebyshev nodes in c^2); the (c1, c2) quadrature is split at
    c1 = c2.  Shares no collision integral with path 1.
    """

    #: theta of the tests (both d)
    THETA = 0.25

    def __init__(self, eps: float, dim: int, res: Resolution):
        self.eps, self.dim, self.res = float(eps), int(dim), res
        self.theta = self.THETA
        self.b = weight_exponent(self.eps, self.dim)
        self.length = _speed_at_weight(res.weight_cut, self.b)
        self.basis = _Basis(res.nodes, self.length)
        n, d = res.nodes, self.dim
        nt = n  # see the class docstring
        self.n_tests = nt
        xt = self.length**2
        om = _omega(d)
        # left-hand side: A[i, j] = Int Omega c^d exp(-W) psi_i'(c) P_j(c^2) dc
        n_panels = max(1, int(math.ceil(self.length / res.panel)))
        qc, qw = _panels(np.linspace(0.0, self.length, n_panels + 1), res.radial)
        self._moment_rows = self.basis.matrix(qc**2) * (om * qw * qc ** (d - 1) * np.exp(-_w(qc, self.b)))[:, None]
        self.qc = qc
        y = 2 * qc**2 / xt - 1
        tcheb = np.polynomial.chebyshev.chebvander(y, nt - 1)  # (q, i)
        dcheb = np.stack([np.polynomial.chebyshev.chebval(y, np.polynomial.chebyshev.chebder(np.eye(nt)[i]))
                          for i in range(nt)], axis=1) if nt > 1 else np.zeros_like(tcheb)
        ew = np.exp(self.theta * _w(qc, self.b))
        wprime = _cw_prime(qc, self.b) / np.where(qc > 0, qc, 1.0)
        dpsi = ew[:, None] * (self.theta * wprime[:, None] * tcheb + dcheb * (4 * qc / xt)[:, None])
        self.lhs = (dpsi * (om * qw * qc**d * np.exp(-_w(qc, self.b)))[:, None]).T @ self.basis.matrix(qc**2)
        # collision tensor T[i, j, k] = 1/2 Omega Sum_pairs w K_i(c1, c2) F_j(c1) F_k(c2)
        # K_psi is symmetric in (c1, c2): only half the pairs are evaluated (see the class docstring)
        c1, c2, w = _quadrature_pairs(self.length, 0.0, res.radial, res.panel, half=True)
        # psi_i(s') <= exp(theta (W1 + W2)) (energy falls, W is subadditive in c^2), so a pair adds
        # at most ~exp(-(1 - theta)(W1 + W2)) to an O(1) equation: drop it below round-off
        keep = (1.0 - self.theta) * (_w(c1, self.b) + _w(c2, self.b)) <= kern._PRUNE
        c1, c2, w = c1[keep], c2[keep], w[keep]
        kv = np.empty((c1.size, nt))
        gx, gw = _gauss(res.angular)
        kern.weak_kernel_values(c1, c2, self.eps, d, 1, self.b, np.array([xt]), self.theta, gx, gw, kv)
        tensor = np.zeros((nt, n, n))
        starts = np.flatnonzero(np.r_[True, c1[1:] != c1[:-1]])
        ends = np.r_[starts[1:], c1.size]
        for s0, s1 in zip(starts, ends):
            a = c1[s0]
            fa = om * a ** (d - 1) * math.exp(-float(_w(a, self.b))) * self.basis.matrix([a * a])[0]
            cc = c2[s0:s1]
            fb = self.basis.matrix(cc**2) * (om * cc ** (d - 1) * np.exp(-_w(cc, self.b)) * w[s0:s1])[:, None]
            inner = kv[s0:s1].T @ fb  # (i, k)
            tensor += inner[:, None, :] * fa[None, :, None]
        self.tensor = 0.5 * om * tensor

    def moment_vector(self, psi) -> np.ndarray:
        return np.asarray(psi(self.qc), dtype=float) @ self._moment_rows

    def residual(self, h, lam):
        return -lam * (self.lhs @ h) - np.einsum("ijk,j,k->i", self.tensor, h, h)

    def jacobian(self, h, lam):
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
    r"""Path 2: the weak-form Petrov-Galerkin solution at one eps (see :class:`_WeakGalerkin`).

    Started from ``start`` (a path-1 solution or None: Maxwellian).  Returns a dict with
    eps, dim, a2..a10 ("coefficients"), lam, the residual (max |equation|, the constraints
    exact), and converged.  A cross-check of :func:`solve_hcs`, not a replacement (slower).
    The result does not depend on the start, so the agreement of the paths is not inherited:
    from the Maxwellian and from path 1's solution a2..a6 agree to 3.0e-11, 3.9e-12, 3.1e-16 in
    d = 3 and 2.2e-11, 1.7e-12, 2.9e-15 in d = 2 at eps = 0.1, 0.5, 0.9 (default resolution).
    """
    d = check_dim(dim)
    res = weak_resolution(d) if resolution is None else resolution
    gal = _WeakGalerkin(eps, d, res)
    c = gal.basis.c
    if start is None:
        h = np.exp(_w(c, gal.b) - c * c) / math.pi ** (d / 2)
        from sonine.theory.predictions import cooling_rate

        lam = float(cooling_rate(eps, d)) / d
    else:
        cc = np.minimum(c, start.length)
        h = _Basis(start.resolution.nodes, start.length).matrix(cc * cc) @ start.h
        h = h * np.exp(_w(c, gal.b) - _w(c, start.weight_b))
        lam = start.lam
    cons = np.array([gal.moment_vector(lambda x: np.ones_like(x)), gal.moment_vector(lambda x: x * x)])
    # Newton steps in h itself: with the tests of _WeakGalerkin the Jacobian has full rank and the
    # solution does not depend on the start (an earlier d = 3 form stepped in z = exp(W) h: the
    # tail's directions, weighed by exp(-W) in its equations, were near-null and the minimum-norm
    # step left them at the start)
    C = np.hstack([cons, np.zeros((2, 1))])
    target = np.array([1.0, d / 2])
    q, _r = np.linalg.qr(C.T, mode="complete")
    null, pinv = q[:, 2:], np.linalg.pinv(C)
    a_rows = np.array([gal.moment_vector(lambda x, p=p: sonine_polynomial(p, x * x, d)) for p in range(2, 4)])
    prev = a_rows @ h
    moved = math.inf
    for _ in range(maxiter):
        r = gal.residual(h, lam)
        jac = gal.jacobian(h, lam)
        z = np.concatenate([h, [lam]])
        dp = pinv @ (target - C @ z)
        y, *_ = np.linalg.lstsq(jac @ null, -(r + jac @ dp), rcond=None)
        step = dp + null @ y
        h, lam = h + step[:-1], lam + step[-1]
        if not np.all(np.isfinite(h)):
            break
        now = a_rows @ h
        moved, prev = float(np.max(np.abs(now - prev))), now
        if moved < 1e-13:
            break
    final = float(np.max(np.abs(gal.residual(h, lam))))
    ok = bool(np.all(np.isfinite(h)) and final < 1e-10 and moved < 1e-8)
    op_like = gal
    coeffs = {}
    for p in range(2, 11):
        norm = math.exp(gammaln(p + 1) + gammaln(d / 2) - gammaln(p + d / 2))
        coeffs[p] = float(norm * (op_like.moment_vector(lambda x, p=p: sonine_polynomial(p, x * x, d)) @ h))
    return {"eps": float(eps), "dim": d, "coefficients": coeffs, "lam": float(lam),
            "residual": final, "converged": ok, "last_change": moved, "resolution": res}
