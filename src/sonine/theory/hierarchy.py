r"""The Sonine hierarchy truncated at order k0 (2 <= k0 <= 10), d = 2 and 3.

With f = phi [1 + sum_{k=2}^{k0} a_k S_k(c^2)] the stationarity conditions
(eq:mu2mup)

    d mu_p = p mu_2 <c^p>,      p = 4, 6, ..., 2 k0,

are k0 - 1 equations for a_2..a_k0.  mu_p = K_d a.M_p.a is the exact quadratic
form of :mod:`sonine.theory.collision` (eq:mupviaDelta) and <c^{2m}> is linear
in the a_k (eq:ckak, the same form in any d), so the "non-linear" system
is cubic in the unknowns and nothing is dropped.  The "linearised" variant
drops every product of two or more a_k in mu_p and in mu_2 <c^p>, as the
paper does for (eq:a3lin) at k0 = 3; it is a linear system at any order.

Each equation is reported in the dimensionless form

    R_p(a) = [d mu_p - p mu_2 <c^p>] / (p K_d <c^p>_Maxwell),

which is O(1 - eps^2) for every p, so one absolute tolerance fits all orders.

The non-linear branch is followed from eps = 1 (where a = 0 exactly: the
Maxwellian is the elastic fixed point) downwards in steps <= 0.005 by natural-
parameter continuation: a secant predictor from the same branch, Newton's
method with the analytic Jacobian at every step (polished to round-off), and
the solution of order k0 - 1 (with the predicted a_k0 appended) as a second
seed.  A failing step is halved (down to ~3e-7); if it still fails the branch
is declared broken, with the eps where that happens and the reason:

- ``"fold"``: no solution continuous with the branch just below eps_break; the
  branch turns back there (the Jacobian becomes singular, its smallest
  singular value vanishing like sqrt(eps - eps_break), or changes sign);
- ``"jump"``: the only nearby solution is far from the extrapolated branch;
- ``"diverged"``: some |a_k| exceeds the bound (1e3).

Below the break every value is NaN and ``valid`` is False; nothing silently
wrong is returned.  With the exact mu_p the even truncations fold: in d = 3
at k0 = 6, 8, 10 (eps_break ~ 0.128, 0.286, 0.377), in d = 2 at
k0 = 4, 6, 8, 10 (~ 0.134, 0.338, 0.437, 0.501); the odd ones reach eps = 0.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import binom, gammaln

from sonine._validate import ParameterError, check_dim
from sonine.theory.collision import KMAX, collision_matrices
from sonine.theory.states import HCS, DrivenState, as_state, closure

__all__ = [
    "HierarchySolution",
    "solve_hierarchy",
    "solve_linearised",
    "hierarchy_residual",
    "hierarchy_jacobian",
    "moment_rows",
    "newton",
]


def _check_order(order) -> int:
    try:
        k0 = int(order)
    except (TypeError, ValueError):
        raise ParameterError(f"order (truncation k0) must be an integer in [2, {KMAX}], got {order!r}") from None
    if k0 != order or not 2 <= k0 <= KMAX:
        raise ParameterError(f"order (truncation k0) must be an integer in [2, {KMAX}], got {order!r}")
    return k0


def moment_rows(order: int, dim: int) -> np.ndarray:
    r"""Rows L[m, j] with <c^{2m}> = sum_j L[m, j] a_j, m, j = 0..order (a_0 = 1).

    L[m, j] = Gamma(m + d/2)/Gamma(d/2) (-1)^j C(m, j) for j <= m (eq:ckak, eq:c4c6).
    """
    m = np.arange(order + 1)[:, None]
    j = np.arange(order + 1)[None, :]
    sign = np.where(j % 2 == 0, 1.0, -1.0)
    scale = np.exp(gammaln(m + dim / 2) - gammaln(dim / 2))
    return np.where(j <= m, scale * sign * binom(m, j), 0.0)


def _full(a: np.ndarray) -> np.ndarray:
    head = np.zeros(a.shape[:-1] + (2,))
    head[..., 0] = 1.0
    return np.concatenate([head, a], axis=-1)


@dataclass(frozen=True)
class _System:
    """Collision matrices, moment rows and the state's closure of the order-k0 hierarchy at given eps.

    For a driven state (``closure_coefficients`` not None) the equations are
    d m_p = (A + B m_2) <c^(p-2)> + (C + D m_2) <c^p> (:func:`sonine.theory.states.closure`);
    for hcs the closure is d m_p = p m_2 <c^p> (eq:mu2mup).
    """

    dim: int
    order: int
    mats: np.ndarray  # eps.shape + (order+1, order+1, order+1): [.., m, k, l] = M_{2m}(k, l)
    rows: np.ndarray  # (order+1, order+1)
    scale: np.ndarray  # (order+1,): p <c^p>_Maxwell, p = 2m (times 1 + g for a bath)
    closure_coefficients: np.ndarray | None = None  # (4, order+1): A, B, C, D at p = 2m

    @classmethod
    def build(cls, eps, dim: int, order: int, state: DrivenState = HCS) -> "_System":
        mats = collision_matrices(2 * order, order, dim, eps)
        return cls.from_matrices(mats, dim, order, state)

    @classmethod
    def from_matrices(cls, mats, dim: int, order: int, state: DrivenState = HCS) -> "_System":
        rows = moment_rows(order, dim)
        scale = 2 * np.arange(order + 1) * rows[:, 0]
        scale[0] = 1.0
        if state.is_hcs:
            return cls(dim, order, mats, rows, scale)
        coeffs = np.array(closure(state, 2.0 * np.arange(order + 1), dim))
        # the bath's terms grow like g: keep R_p O(1 - eps^2) for every friction
        scale = scale * (1.0 + abs(state.reduced_friction(dim)))
        return cls(dim, order, mats, rows, scale, coeffs)

    def truncated(self, mats, order: int) -> "_System":
        """The same state's system of a lower order ``order`` with ``mats`` (already truncated)."""
        k = order + 1
        coeffs = None if self.closure_coefficients is None else self.closure_coefficients[:, :k]
        return _System(self.dim, order, mats, self.rows[:k, :k], self.scale[:k], coeffs)

    def _driven(self, mu, moments, Ma, jacobian: bool):
        """Residual (and Jacobian) of a driven state's closure; shapes as in :meth:`evaluate`."""
        a_, b_, c_, d_ = self.closure_coefficients
        prev = np.zeros_like(moments)
        prev[..., 1:] = moments[..., :-1]
        mu2 = mu[..., 1:2]
        first = a_ + b_ * mu2
        second = c_ + d_ * mu2
        r = ((self.dim * mu - first * prev - second * moments) / self.scale)[..., 2:]
        if not jacobian:
            return r
        rows_prev = np.zeros_like(self.rows)
        rows_prev[1:] = self.rows[:-1]
        jac = 2 * self.dim * Ma - (
            (b_ * prev + d_ * moments)[..., :, None] * 2 * Ma[..., 1:2, :]
            + first[..., :, None] * rows_prev + second[..., :, None] * self.rows
        )
        jac = jac / self.scale[:, None]
        return r, jac[..., 2:, 2:]

    def evaluate(self, a: np.ndarray, jacobian: bool = True):
        """(R, dR/da): R_p for p = 4..2k0, shape (..., k0 - 1), and the analytic Jacobian
        dR_p/da_j, j = 2..k0, shape (..., k0 - 1, k0 - 1); ``a`` = (a_2..a_k0).

        R_p = [d A.M_p.A - p (A.M_2.A) (L_p.A)] / s_p and
        dR_p/da_j = [2 d (M_p A)_j - p (2 (M_2 A)_j (L_p.A) + (A.M_2.A) L_{p,j})] / s_p.
        """
        A = _full(a)
        Ma = (self.mats @ A[..., None, :, None])[..., 0]  # (.., m, k): (M_{2m} A)_k
        mu = np.sum(Ma * A[..., None, :], axis=-1)  # (.., m): mu_{2m} / K_d
        moments = A @ self.rows.T  # (.., m): <c^{2m}>
        if self.closure_coefficients is not None:
            return self._driven(mu, moments, Ma, jacobian)
        p = 2 * np.arange(self.order + 1)
        r = ((self.dim * mu - p * mu[..., 1:2] * moments) / self.scale)[..., 2:]
        if not jacobian:
            return r
        jac = 2 * self.dim * Ma - p[:, None] * (
            2 * Ma[..., 1:2, :] * moments[..., :, None] + mu[..., 1, None, None] * self.rows
        )
        jac = jac / self.scale[:, None]
        return r, jac[..., 2:, 2:]

    def residual(self, a: np.ndarray) -> np.ndarray:
        """R_p for p = 4..2k0, shape (..., k0 - 1)."""
        return self.evaluate(a, jacobian=False)

    def jacobian(self, a: np.ndarray) -> np.ndarray:
        """dR_p/da_j, p = 4..2k0, j = 2..k0: shape (..., k0 - 1, k0 - 1)."""
        return self.evaluate(a)[1]

    def linear(self) -> tuple[np.ndarray, np.ndarray]:
        """Linearised system J0 a = -R(0): (J0, R(0)); every product of a_k's dropped."""
        zero = np.zeros(self.mats.shape[:-3] + (self.order - 1,))
        return self.jacobian(zero), self.residual(zero)


def hierarchy_residual(coefficients, eps, dim: int, state=None, friction=None) -> np.ndarray:
    r"""R_p = [d mu_p - p mu_2 <c^p>] / (p K_d <c^p>_Maxwell), p = 4..2k0  (eq:mu2mup).

    ``coefficients`` = (a_2, ..., a_k0), shape (..., k0 - 1), broadcast against ``eps``.
    Full quadratic mu_p (eq:mupviaDelta), no linearisation.  Zero for a solution.
    A driven ``state`` (white noise, the Fokker-Planck bath) replaces p mu_2 <c^p> by its closure
    (:func:`sonine.theory.states.closure`) and divides by 1 + gamma*/K_d as well.
    """
    a = np.asarray(coefficients, dtype=float)
    order = _check_order(a.shape[-1] + 1)
    return _System.build(eps, check_dim(dim), order, as_state(state, friction)).residual(a)


def hierarchy_jacobian(coefficients, eps, dim: int, state=None, friction=None) -> np.ndarray:
    """Analytic Jacobian dR_p/da_j of :func:`hierarchy_residual`, shape (..., k0 - 1, k0 - 1)."""
    a = np.asarray(coefficients, dtype=float)
    order = _check_order(a.shape[-1] + 1)
    return _System.build(eps, check_dim(dim), order, as_state(state, friction)).jacobian(a)


def newton(system: _System, a0: np.ndarray, tol: float = 1e-12, maxiter: int = 25):
    """Vectorised Newton iteration on ``system``; returns (a, converged, max |R|).

    Converged means max|R| <= tol (R is scaled to O(1), see the module docstring).
    Points whose Jacobian is singular or whose iterate blows up stop early as not
    converged.
    """
    a = np.array(a0, dtype=float, copy=True)
    if a.ndim == 1 and system.mats.ndim == 3 and system.closure_coefficients is None:
        a, ok, res = _newton_single(system, a, tol, maxiter)
        return a, np.asarray(ok), np.asarray(res)
    failed = np.zeros(a.shape[:-1], dtype=bool)
    for _ in range(maxiter):
        with np.errstate(all="ignore"):
            r, jac = system.evaluate(a)
            res = np.max(np.abs(r), axis=-1)
        failed |= ~np.isfinite(res) | (res > 1e8)
        active = ~(res <= tol) & ~failed
        if not np.any(active):
            break
        jac = np.where(active[..., None, None], jac, np.eye(a.shape[-1]))
        r = np.where(active[..., None], r, 0.0)
        try:
            step = np.linalg.solve(jac, r[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.full(a.shape, np.nan)
            flat_j, flat_r = jac.reshape(-1, *jac.shape[-2:]), r.reshape(-1, r.shape[-1])
            for i in range(flat_r.shape[0]):
                try:
                    step.reshape(-1, a.shape[-1])[i] = np.linalg.solve(flat_j[i], flat_r[i])
                except np.linalg.LinAlgError:
                    pass
        failed |= ~np.all(np.isfinite(step), axis=-1)
        a = np.where((active & ~failed)[..., None], a - step, a)
    with np.errstate(all="ignore"):
        r, jac = system.evaluate(a)
        res = np.max(np.abs(r), axis=-1)
        # one polishing step where converged; kept only where it does not increase |R|
        ok = ~failed & (res <= tol) & np.all(np.isfinite(a), axis=-1)
        if np.any(ok):
            jac = np.where(ok[..., None, None], jac, np.eye(a.shape[-1]))
            try:
                polished = a - np.linalg.solve(jac, np.where(ok[..., None], r, 0.0)[..., None])[..., 0]
                new_res = np.max(np.abs(system.residual(polished)), axis=-1)
                better = ok & (new_res <= res)
                a = np.where(better[..., None], polished, a)
                res = np.where(better, new_res, res)
            except np.linalg.LinAlgError:
                pass
    converged = ~failed & (res <= tol) & np.all(np.isfinite(a), axis=-1)
    return a, converged, res


def _newton_single(system: _System, a: np.ndarray, tol: float, maxiter: int):
    """:func:`newton` for one eps (the continuation's inner loop), without batch overhead.

    Once max|R| <= tol one more Newton step polishes the root to round-off (the best
    iterate is kept), so the relative accuracy does not degrade as a -> 0 near eps = 1.
    """
    mats, rows, scale, d = system.mats, system.rows, system.scale, system.dim
    p = 2.0 * np.arange(system.order + 1)
    A = np.zeros(system.order + 1)
    A[0] = 1.0
    best_a, best_res, polished = a, np.inf, False
    with np.errstate(all="ignore"):
        for _ in range(maxiter + 1):
            A[2:] = a
            Ma = mats @ A
            mu = Ma @ A
            moments = rows @ A
            r = ((d * mu - p * mu[1] * moments) / scale)[2:]
            res = float(np.max(np.abs(r)))
            if not np.isfinite(res) or res > 1e8:
                break
            if res <= best_res:
                best_a, best_res = a, res
            if polished or res == 0.0:
                break
            if res <= tol:
                polished = True
            jac = (2 * d * Ma - p[:, None] * (2 * np.outer(moments, Ma[1]) + mu[1] * rows)) / scale[:, None]
            try:
                a = a - np.linalg.solve(jac[2:, 2:], r)
            except np.linalg.LinAlgError:
                break
    ok = bool(best_res <= tol and np.all(np.isfinite(best_a)))
    return best_a, ok, best_res


def solve_linearised(eps, dim: int, order: int, state=None, friction=None) -> np.ndarray:
    r"""The linearised hierarchy at order k0: a_2..a_k0, shape eps.shape + (k0 - 1,).

    Insert mu_p linear in the a_k and <c^p> (eq:ckak) into d mu_p = p mu_2 <c^p>
    (eq:mu2mup) for p = 4..2k0, expand mu_2 <c^p>, drop every product of
    coefficients and solve the linear system.  At k0 = 3, d = 3 this is
    (eq:a3lin) exactly; at k0 = 2 it is van Noije & Ernst's a2.  At eps = 1
    the solution is exactly 0.  Valid for 0 <= eps <= 1.  A driven ``state``
    (``friction`` for the bath) uses its moment closure (:func:`sonine.theory.states.closure`) instead of (eq:mu2mup).
    """
    d = check_dim(dim)
    k0 = _check_order(order)
    e = np.asarray(eps, dtype=float)
    system = _System.build(e, d, k0, as_state(state, friction))
    jac, r0 = system.linear()
    a = -np.linalg.solve(jac, r0[..., None])[..., 0]
    return np.where((e == 1.0)[..., None], 0.0, a)


@dataclass(frozen=True)
class HierarchySolution:
    """Solution of the order-k0 hierarchy on an eps grid.

    Attributes
    ----------
    eps : (n,) the requested restitution values, in the order given.
    dim, order : dimension and truncation order k0.
    coefficients : (n, k0 - 1) a_2..a_k0 (NaN where ``valid`` is False).
    valid : (n,) bool, True where the branch exists and was followed.
    residual : (n,) max |R_p| of the returned solution (NaN where invalid).
    eps_break : the eps where the branch stops (None if it reaches min(eps)); all eps
        below it are invalid.
    reason : None, "fold", "jump" or "diverged" (see the module docstring).
    linearised : whether this is the linearised variant (always valid where solvable).
    state, friction : the homogeneous state (:data:`sonine.theory.states.STATES`) and its reduced friction (bath only).
    """

    eps: np.ndarray
    dim: int
    order: int
    coefficients: np.ndarray
    valid: np.ndarray
    residual: np.ndarray
    eps_break: float | None = None
    reason: str | None = None
    linearised: bool = False
    state: str = "hcs"
    friction: float | None = None

    def coefficient(self, k: int) -> np.ndarray:
        """a_k on the eps grid (k = 2..k0)."""
        if not 2 <= k <= self.order:
            raise ParameterError(f"k must be an integer in [2, {self.order}], got {k!r}")
        return self.coefficients[:, k - 2]

    def __repr__(self) -> str:
        """Order, dimension, the eps range and where the branch holds (the arrays are in the fields)."""
        eps = np.atleast_1d(self.eps)
        span = f"{eps.size} eps in [{eps.min():g}, {eps.max():g}]" if eps.size else "no eps"
        valid = np.asarray(self.valid, dtype=bool)
        if valid.all():
            state = "all valid"
        else:
            state = f"{int(valid.sum())} valid"
            if self.eps_break is not None:
                state += f", branch ends at eps = {self.eps_break:g} ({self.reason})"
        kind = "linearised " if self.linearised else ""
        return f"HierarchySolution({kind}order k0 = {self.order}, d = {self.dim}, {span}, {state})"

    def to_dict(self) -> dict:
        """Plain Python: eps, a2..a_k0 as lists (None where invalid), valid, residual and the branch fields."""
        def plain(x):
            x = np.asarray(x, dtype=float)
            return np.where(np.isfinite(x), x, None).tolist()

        out = {"eps": plain(self.eps), "dim": int(self.dim), "order": int(self.order)}
        for k in range(2, self.order + 1):
            out[f"a{k}"] = plain(self.coefficient(k))
        out.update(valid=[bool(v) for v in np.atleast_1d(self.valid)], residual=plain(self.residual),
                   eps_break=None if self.eps_break is None else float(self.eps_break), reason=self.reason,
                   linearised=bool(self.linearised))
        return out


def _eps_values(eps) -> np.ndarray:
    e = np.atleast_1d(np.asarray(eps, dtype=float))
    if e.ndim != 1 or e.size == 0:
        raise ParameterError("eps must be a value or a non-empty one-dimensional list in (0, 1]")
    if not np.all(np.isfinite(e) & (e > 0.0) & (e <= 1.0)):
        raise ParameterError("eps (restitution) must lie in (0, 1]")
    return e


class _Tables:
    """Order-k0 collision matrices per eps, shared by the branches of every order K <= k0."""

    def __init__(self, dim: int, order: int, grid: np.ndarray, state: DrivenState = HCS):
        self.dim, self.order = dim, order
        self._full = _System.build(np.asarray(grid), dim, order, state)
        self._index = {float(x): i for i, x in enumerate(grid)}
        self._extra: dict[float, np.ndarray] = {}

    def system(self, eps: float, order: int) -> _System:
        eps = float(eps)
        if eps in self._index:
            mats = self._full.mats[self._index[eps]]
        else:
            if eps not in self._extra:
                self._extra[eps] = collision_matrices(2 * self.order, self.order, self.dim, eps)
            mats = self._extra[eps]
        k = order + 1
        return self._full.truncated(mats[:k, :k, :k], order)


class _Branch:
    """Natural-parameter continuation of one order-K branch, eps decreasing from 1."""

    def __init__(self, tables: "_Tables", order: int, tol: float, max_halvings: int, bound: float):
        self.tables, self.dim, self.order, self.tol = tables, tables.dim, order, tol
        self.max_halvings, self.bound = max_halvings, bound
        self.history = [(1.0, np.zeros(order - 1))]  # accepted (eps, a), eps decreasing
        self.det_sign = np.sign(np.linalg.det(self._system(1.0).jacobian(np.zeros(order - 1))))
        self.broken: tuple[float, str] | None = None

    def _system(self, eps: float) -> _System:
        return self.tables.system(eps, self.order)

    def _predict(self, eps: float) -> np.ndarray:
        (e1, a1) = self.history[-1]
        if len(self.history) < 2:  # leaving eps = 1: the linearised solution is exact to O((1-eps)^2)
            jac, r0 = self._system(eps).linear()
            return -np.linalg.solve(jac, r0)
        (e0, a0) = self.history[-2]
        return a1 + (a1 - a0) * (eps - e1) / (e1 - e0)

    def _try(self, eps: float, seed: np.ndarray | None):
        """Newton at one eps from the predictor (and, failing that, from ``seed``)."""
        system = self._system(eps)
        pred = self._predict(eps)
        e1, a1 = self.history[-1]
        # a secant predictor is off by O(h^2 a''); a converged point much further away is another branch
        change = np.max(np.abs(a1 - self.history[-2][1])) if len(self.history) > 1 else 0.0
        allowed = 1e-3 * (1 + np.max(np.abs(pred))) + 4 * change
        outcome = "no-convergence"
        for guess in (pred, seed):
            if guess is None:
                continue
            a, ok, _res = newton(system, guess, tol=self.tol)
            if not ok:
                continue
            if np.max(np.abs(a)) > self.bound:
                outcome = "diverged"
                continue
            if np.max(np.abs(a - pred)) > allowed:
                outcome = "jump"
                continue
            sign = np.sign(np.linalg.det(system.jacobian(a)))
            if sign != self.det_sign:
                outcome = "fold"
                continue
            return a, "ok"
        return None, outcome

    def advance(self, target: float, seed: np.ndarray | None) -> np.ndarray | None:
        """Continue to ``target`` (< last eps) with step halving; None once broken."""
        if self.broken is not None:
            return None
        while self.history[-1][0] > target:
            e1 = self.history[-1][0]
            h = e1 - target
            for _ in range(self.max_halvings + 1):
                a, outcome = self._try(e1 - h, seed if e1 - h == target else None)
                if a is not None:
                    break
                h /= 2
            if a is None:
                reason = "fold" if outcome == "no-convergence" else outcome
                self.broken = (e1, reason)
                return None
            self.history.append((e1 - h, a))
        return self.history[-1][1]


def solve_hierarchies(eps, dim: int, order: int, *, step: float = 0.005, tol: float = 1e-12,
                      max_halvings: int = 14, bound: float = 1e3, state=None,
                      friction=None) -> dict[int, HierarchySolution]:
    r"""Non-linear hierarchies of every order K = 2..``order`` on the eps values given.

    Each order is followed from eps = 1 (a = 0) downwards with steps <= ``step``
    through every requested eps, by Newton's method with the analytic Jacobian
    (converged: max |R_p| <= ``tol``); the secant predictor comes from the same
    branch and the solution of order K - 1 (with the predicted a_K appended) is
    the second seed.  A step that fails is halved up to ``max_halvings`` times;
    if it still fails the branch ends there: ``"fold"`` (no solution just below
    eps_break; the Jacobian changes sign or Newton finds nothing nearby),
    ``"jump"`` (the only nearby solution is far from the extrapolated branch) or
    ``"diverged"`` (|a_k| > ``bound``).  Returns {K: HierarchySolution}.
    ``state``/``friction``: the homogeneous state whose moment closure (:func:`sonine.theory.states.closure`) the
    equations use (default hcs, eq:mu2mup); every state has a = 0 at eps = 1.
    """
    st = as_state(state, friction)
    d = check_dim(dim)
    k0 = _check_order(order)
    e = _eps_values(eps)
    emin = float(e.min())
    n = int(np.ceil((1.0 - emin) / step - 1e-9))
    steps = [x for x in 1.0 - step * np.arange(1, n + 1) if np.min(np.abs(x - e)) > 1e-9 * step]
    path = np.unique(np.concatenate([steps, e]))
    path = path[(path >= emin) & (path < 1.0)][::-1]
    results: dict[int, HierarchySolution] = {}
    lower: dict[float, np.ndarray] = {}
    tables = _Tables(d, k0, np.concatenate([[1.0], path]), st)
    for K in range(2, k0 + 1):
        branch = _Branch(tables, K, tol, max_halvings, bound)
        found: dict[float, np.ndarray] = {1.0: np.zeros(K - 1)}
        for x in path:
            seed = None
            if x in lower:
                seed = np.append(lower[x], branch._predict(x)[-1])
            a = branch.advance(float(x), seed)
            if a is None:
                break
            found[float(x)] = a
        coeffs = np.full((e.size, K - 1), np.nan)
        valid = np.zeros(e.size, dtype=bool)
        for i, x in enumerate(e):
            if float(x) in found:
                coeffs[i] = found[float(x)]
                valid[i] = True
        res = np.full(e.size, np.nan)
        if valid.any():
            res[valid] = np.max(np.abs(hierarchy_residual(coeffs[valid], e[valid], d, st)), axis=-1)
            res[valid & (e == 1.0)] = 0.0
        eps_break, reason = branch.broken if branch.broken else (None, None)
        results[K] = HierarchySolution(e, d, K, coeffs, valid, res, eps_break, reason,
                                       state=st.name, friction=st.friction)
        lower = found
    return results


def solve_hierarchy(eps, dim: int, order: int, linearised: bool = False, state=None, friction=None,
                    **options) -> HierarchySolution:
    r"""The order-k0 Sonine hierarchy (eq:mu2mup), p = 4..2k0, for a_2..a_k0.

    Non-linear (default): the full quadratic mu_p (eq:mupviaDelta) and the
    products mu_2 <c^p> kept, followed from eps = 1 by continuation (see
    :func:`solve_hierarchies`, whose keyword ``options`` are accepted).
    ``linearised=True``: every product of coefficients dropped, a linear system
    (:func:`solve_linearised`; (eq:a3lin) at k0 = 3, d = 3), valid wherever it is
    non-singular.  eps in (0, 1], d = 2, 3, 2 <= k0 <= 10.  The residual stored
    is max |R_p| (non-linear) or of the linear system (linearised).  ``state`` (and
    ``friction`` for the bath) selects its moment closure (:func:`sonine.theory.states.closure`); default hcs.
    """
    st = as_state(state, friction)
    d = check_dim(dim)
    k0 = _check_order(order)
    e = _eps_values(eps)
    if not linearised:
        return solve_hierarchies(e, d, k0, state=st, **options)[k0]
    system = _System.build(e, d, k0, st)
    jac, r0 = system.linear()
    with np.errstate(all="ignore"):
        a = solve_linearised(e, d, k0, st)
        lin_res = np.max(np.abs(np.einsum("...ij,...j->...i", jac, a) + r0), axis=-1)
    valid = np.isfinite(a).all(axis=-1)
    a = np.where(valid[..., None], a, np.nan)
    return HierarchySolution(e, d, k0, a, valid, np.where(valid, lin_res, np.nan), linearised=True,
                             state=st.name, friction=st.friction)
