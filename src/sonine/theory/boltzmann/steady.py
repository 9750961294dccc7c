r"""The steady scaled state: Newton's method on the collocated equation, and continuation in eps.

The N collocation equations (lambda A + B) h = exp(W) I[f, f] at the nodes, each divided by
its own scale, and mass and <c^2> = d/2 are N + 2 conditions on the N + 1 unknowns (h, lambda):
consistent up to the discretisation error, since the mass moment of the equation vanishes
identically in the continuum.  Newton's method solves them as least squares with the
constraints imposed exactly; the least-squares residual is the ``residual`` reported.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from sonine._validate import ParameterError, check_dim, check_positive, check_restitution
from sonine.theory.boltzmann.basis import Resolution, SpeedGrid, evaluate_f, speed_at_weight, weight
from sonine.theory.boltzmann.diagnostics import coefficients_and_moments, cooling_rate_of, tail_fit
from sonine.theory.boltzmann.operator import CollisionOperator
from sonine.theory.boltzmann.scaling import scaling_terms
from sonine.theory.boltzmann.solution import DEFAULT_TOLERANCE, HCSSolution, maxwellian_start, transferred_start
from sonine.theory.predictions import cooling_rate
from sonine.theory.states import as_state

__all__ = ["Constraints", "SteadyEquation", "jacobian", "newton", "residual", "solve_hcs"]


class Constraints:
    """Linear conditions C z = target on z = (h, lambda), met exactly by every Newton step.

    ``rows``: one row per condition on h (lambda enters none of them).
    """

    def __init__(self, rows, target):
        cons = np.array(rows)
        self.C = np.hstack([cons, np.zeros((cons.shape[0], 1))])
        self.target = np.array(target)
        q, _r = np.linalg.qr(self.C.T, mode="complete")
        self.null = q[:, cons.shape[0]:]
        self.pinv = np.linalg.pinv(self.C)

    @classmethod
    def normalisation(cls, grid: SpeedGrid, extra_rows=(), extra_target=()) -> "Constraints":
        """Mass Int f d^dc = 1 and <c^2> = d/2, then the ``extra`` conditions."""
        rows = [grid.moment_vector(lambda c: np.ones_like(c)), grid.moment_vector(lambda c: c * c), *extra_rows]
        return cls(rows, [1.0, grid.dim / 2, *extra_target])

    def step(self, jac: np.ndarray, r: np.ndarray, z: np.ndarray) -> np.ndarray:
        """dz with C (z + dz) = target and jac dz = -r in least squares on the null space of C."""
        dp = self.pinv @ (self.target - self.C @ z)
        y, *_ = np.linalg.lstsq(jac @ self.null, -(r + jac @ dp), rcond=None)
        return dp + self.null @ y


@dataclass(frozen=True)
class SteadyEquation:
    """(lambda A + B) h = exp(W) I[f, f] on the nodes of ``op``: one state's scaled equation.

    ``lin_a``, ``lin_b``: the scaling terms of :func:`sonine.theory.boltzmann.scaling.scaling_terms`
    (``lin_b`` None for the cooling state); ``drive``: the friction's share |gamma*| d of the row scale.
    """

    op: CollisionOperator
    lin_a: np.ndarray
    lin_b: np.ndarray | None
    drive: float

    @classmethod
    def of(cls, op: CollisionOperator, state) -> "SteadyEquation":
        st = as_state(state)
        lin_a, lin_b = scaling_terms(op, st)
        return cls(op, lin_a, lin_b, 0.0 if st.is_hcs else abs(st.gamma) * op.dim)


def residual(eq: SteadyEquation, h: np.ndarray, lam: float):
    """(r, scale): r_n = [(lambda A + B) h - exp(W) I]_n * scale_n, scale_n = 1/(1 + |nu(c_n)| + |lambda| d + drive)."""
    op = eq.op
    scale = 1.0 / (1.0 + np.abs(op.frequency @ h) + abs(lam) * op.dim + eq.drive)
    lhs = lam * (eq.lin_a @ h) if eq.lin_b is None else lam * (eq.lin_a @ h) + eq.lin_b @ h
    return (lhs - op.collision(h)) * scale, scale


def jacobian(eq: SteadyEquation, h: np.ndarray, lam: float, scale: np.ndarray) -> np.ndarray:
    """d r / d(h, lambda) at fixed ``scale`` (N x (N + 1))."""
    op = eq.op
    if eq.lin_b is None:
        dh = lam * eq.lin_a - op.collision_jacobian(h)
    else:
        dh = lam * eq.lin_a + eq.lin_b - op.collision_jacobian(h)
    return np.hstack([dh * scale[:, None], ((eq.lin_a @ h) * scale)[:, None]])


def newton(op: CollisionOperator, h0: np.ndarray, lam0: float, maxiter: int = 40, state=None):
    """Least-squares Newton on (h, lambda) with mass and <c^2> imposed exactly, for the state's
    scaling term (None: the cooling state).  Returns (h, lambda, max |r|, converged, iterations).

    A driven state has a second-order (diffusion) term, so one more condition is imposed:
    f = 0 at the end L of the domain, where the true f ~ exp(-A c^(3/2)) is far below
    exp(-W(L)); without it the least-squares problem keeps a direction, confined to the far
    tail, along which Newton does not settle.
    """
    st = as_state(state)
    eq = SteadyEquation.of(op, st)
    if st.is_hcs:
        cons = Constraints.normalisation(op)
    else:
        cons = Constraints.normalisation(op, [op.basis.matrix(np.array([op.basis.X]))[0]], [0.0])
    h, lam = h0.copy(), float(lam0)
    history = []
    for it in range(maxiter):
        r, scale = residual(eq, h, lam)
        step = cons.step(jacobian(eq, h, lam, scale), r, np.concatenate([h, [lam]]))
        h, lam = h + step[:-1], lam + step[-1]
        size = float(np.max(np.abs(step[:-1])) / max(1.0, np.max(np.abs(h))))
        history.append(size)
        if not np.all(np.isfinite(h)):
            break
        if size < 1e-13 or (it > 3 and size < 1e-11 and history[-2] < 1e-9):
            break
    r, _scale = residual(eq, h, lam)
    ok = bool(np.all(np.isfinite(h)) and history and history[-1] < 1e-9)
    return h, lam, float(np.max(np.abs(r))), ok, len(history)


def _predict(prev: HCSSolution | None, op: CollisionOperator):
    """Initial (h, lambda) at op's nodes from a neighbouring solution (or the Maxwellian)."""
    if prev is None:
        return maxwellian_start(op), 0.0
    h = transferred_start(prev, op)
    lam = prev.lam * (1 - op.eps**2) / max(1 - prev.eps**2, 1e-300) if prev.eps < 1 else 0.0
    if prev.eps >= 1.0:
        lam = float(cooling_rate(op.eps, op.dim)) / op.dim
    return h, lam


def _solve_one(eps: float, dim: int, res: Resolution, prev: HCSSolution | None, state=None):
    op = CollisionOperator(eps, dim, res)
    h0, lam0 = _predict(prev, op)
    if eps >= 1.0:  # the Maxwellian, exactly, in every state (the truncated equation is not used)
        h, lam, resid, ok = h0, 0.0, 0.0, True
    else:
        h, lam, resid, ok, _ = newton(op, h0, lam0, state=state)
    return op, h, lam, resid, ok


def _verdict(ok: bool, change: float, tol: float) -> tuple[bool, str]:
    converged = bool(ok and np.isfinite(change) and change <= tol)
    msg = "" if converged else ("Newton did not converge" if not ok else f"refinement change {change:.2e} > {tol:.1e}")
    return converged, msg


def _finish(op, h, lam, resid, ok, change, tol, seconds, res, with_mu2: bool = True, state=None) -> HCSSolution:
    """The solution of one Newton solve, with its diagnostics (mu_2 skipped for intermediate points)."""
    coeffs, moments = coefficients_and_moments(op, h)
    if op.eps >= 1.0 or not with_mu2:  # mu2 = 0 at eps = 1; skipped for intermediate solutions
        mu2 = 0.0
    else:
        f = lambda c: evaluate_f(h, op.basis.n, op.length, op.b, c)  # noqa: E731
        # beyond W = 50 the pairs add < 1e-18 to mu_2
        top = min(op.length, speed_at_weight(50.0, op.b))
        mu2 = cooling_rate_of(f, op.eps, op.dim, top, radial=res.radial, panel=res.panel)
    state = as_state(state)
    tail = tail_fit(op, h, state)
    converged, msg = _verdict(ok, change, tol)
    return HCSSolution(
        eps=op.eps, dim=op.dim, c=op.basis.c.copy(), f=np.exp(-weight(op.basis.c, op.b)) * h, h=h,
        coefficients=coeffs, mu2=mu2, lam=float(lam), tail_b=tail.b, tail_prefactor=tail.prefactor,
        tail_window=tail.window, residual=resid, refinement_change=float(change), converged=converged,
        seconds=seconds, resolution=res, weight_b=op.b, length=op.length, message=msg, moments=moments,
        newton_converged=bool(ok), state=state.name, friction=state.friction, tail_A=tail.A,
    )


def _continuation(targets, max_step: float) -> list[tuple[float, bool]]:
    """(eps, wanted) from eps = 1 down through the descending ``targets`` in steps of at most ``max_step``."""
    path = []
    last = 1.0
    for t in targets:
        while last - t > max_step + 1e-12:
            last = last - max_step
            path.append((last, False))
        path.append((t, True))
        last = t
    return path


def solve_hcs(restitution, dim: int = 3, *, resolution: Resolution | None = None,
              tolerance: float | None = None, max_step: float = 0.1, refine: bool = True,
              progress=None, state=None, friction=None) -> list[HCSSolution]:
    r"""The exact scaled HCS f(c) for each eps in ``restitution`` (path 1, strong collocation).

    Solves ``lambda (d f + c f'(c)) = I[f, f](c)``, ``lambda = mu_2/d`` (eq:fviaI, eq:mu2mup), with
    Int f d^dc = 1 and <c^2> = d/2, c = v / sqrt(2T/m).
    ``state``, ``friction`` (:func:`sonine.theory.states.as_state`): the steady scaled state of
    white noise or of the Fokker-Planck bath instead: the scaling term is that of
    :func:`sonine.theory.boltzmann.scaling.scaling_terms`, the collision operator and everything
    else the same.  Path 2 (:func:`sonine.theory.boltzmann.weak.solve_hcs_weak`) is the cooling
    state's only.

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

    done: dict[float, HCSSolution] = {}
    prev_c = prev_f = None
    for e, wanted in _continuation(sorted(set(float(e) for e in eps), reverse=True), max_step):
        start = time.perf_counter()
        res = res_for(e)
        op, h, lam, resid, ok = _solve_one(e, d, res, prev_c, state=st)
        coarse = _finish(op, h, lam, resid, ok, 0.0, math.inf, 0.0, res, with_mu2=not (wanted and refine), state=st)
        if not wanted:
            prev_c = coarse
            continue
        if refine:
            fine = res.refined()
            opf, hf, lamf, residf, okf = _solve_one(e, d, fine, prev_f if prev_f is not None else coarse, state=st)
            if not okf:  # the coarse solution is the better start
                opf, hf, lamf, residf, okf = _solve_one(e, d, fine, coarse, state=st)
            finec, _ = coefficients_and_moments(opf, hf)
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
