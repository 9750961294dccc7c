r"""The exact time-dependent homogeneous Boltzmann equation of a driven granular gas, on a drive schedule.

Kinetic equation (white noise: gamma = 0; the Fokker-Planck bath: friction gamma > 0):

    d_t f = J[f, f] + gamma d_v.(v f) + (xi^2 / 2) nabla_v^2 f.

Energy: dT/dt = -zeta T - 2 gamma T + m xi^2 (zeta = (2/d) nu0 mu_2).  In the scaled variables
c = v / v_T, v_T = sqrt(2T/m), f = n v_T^-d f~(c, tau), dtau = nu0 dt (nu0 = n sigma^(d-1) v_T),
with the reduced drive gamma*(T) = gamma / nu0(T) and xi*^2(T) = xi^2 / (nu0(T) v_T(T)^2):

    d ln T / d tau = -2 lambda - 2 gamma* + 2 xi*^2,                       lambda = mu_2 / d,
    d f~ / d tau   = I[f~, f~] + (gamma* + (1/2) d ln T/d tau) nabla_c.(c f~) + (xi*^2 / 2) nabla_c^2 f~
                   = I[f~, f~] - lambda nabla_c.(c f~) + xi*^2 (nabla_c.(c f~) + nabla_c^2 f~ / 2).

The friction drops out of the shape equation (a linear drag only rescales v) and acts through
ln T alone; the noise term conserves mass and <c^2> = d/2.  Its steady form, with
xi*^2 = gamma* + lambda, is the driven steady equation of :func:`.scaling.scaling_terms`.

A piece of the schedule holds the drive at a target T_s (T_s/T0; 0: drive off, free cooling):
gamma = gamma*_s nu0(T_s) and xi^2 = (gamma*_s + mu_2^s/d) nu0(T_s) v_T(T_s)^2, mu_2^s the exact
steady cooling rate of that driven state (its :class:`HCSSolution`'s mu2), so that the exact
steady temperature is T_s.  Since nu0 ~ T^(1/2) and nu0 v_T^2 ~ T^(3/2):

    gamma*(T) = gamma*_s (T_s/T)^(1/2),     xi*^2(T) = (gamma*_s + mu_2^s/d) (T_s/T)^(3/2).

Discretisation: the cooling solver's (:mod:`.transient`): f~ = exp(-W) h on the steady solver's
nodes, N = S + L/2 the noise term (:func:`.scaling.hcs_scaling_term`,
:func:`.scaling.laplacian_term`), and

    dh/dtau = (1 - P) (R(h) + xi*^2 N h),   d ln T/dtau = -2 lambda - 2 gamma*(T) + 2 xi*^2(T),

with P the projection that keeps the discrete mass and <c^2> exact (lambda from it, as in free
cooling).  The diffusion term needs a condition at the end L of the domain (free cooling, a pure
outflow there, needs none): f(L) = 0, the steady solver's, imposed weakly by adding
-xi*^2 sigma h(L^2) to the equation of the node nearest L, sigma = max_j |N_0j| (the size of
that row of N).  Without it N has eigenvalues with positive real part, confined to the last
nodes, that the collision loss nu(c) does not always outweigh (eps = 0.9, d = 3: growth at
rate 37 per tau after a free-cooling piece); with it the slowest decay is the physical one
(-5.45 per tau at eps = 0.5, -3.16 at 0.9, d = 3; the same for sigma ten times larger).
The tolerance is absolute on f, 1e-4 rtol of its core size (h at node n to that times
exp(W(c_n))): a tolerance on h itself, at the tail nodes where f ~ exp(-75) h, is spent on
round-off amplified by the diffusion term (entries ~1e5 at x = L^2) and fails the integrator's
Newton iterations; the moments a_2..a_10 move by <= 1e-9 (rtol = 1e-9, eps = 0.5, t <= 40).

Time: t in units of the initial Maxwellian mean free time 1/omega_M(T0), omega_M = 2 K_d nu0,
so dtau/dt = (T/T0)^(1/2) / (2 K_d) and ds/dt = <nu> (T/T0)^(1/2) / (2 K_d), s the collisions per
particle.  The integration runs in t itself (BDF, exact Jacobian), with ln T, tau and s
alongside: the schedule's start times, its events and the samples are all on this clock.  An
event piece starts when ln T first reaches ln(T_event) (a terminal event of the integrator);
the integration restarts from that state with the next drive.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from sonine._validate import ParameterError, _finite_float, check_dim, check_restitution
from sonine.theory.boltzmann.basis import Resolution, weight
from sonine.theory.boltzmann.operator import CollisionOperator
from sonine.theory.boltzmann.scaling import laplacian_term
from sonine.theory.boltzmann.solution import maxwellian_start, transferred_start
from sonine.theory.boltzmann.transient import TRANSIENT_RTOL, CoolingFlow, _observables, largest_change
from sonine.theory.collision import collision_prefactor
from sonine.theory.states import as_state

__all__ = ["DrivePiece", "DrivenFlow", "drive_pieces", "kovacs_hump", "solve_transient_driven"]


@dataclass(frozen=True)
class DrivePiece:
    """The drive at ``target`` (T_s/T0 >= 0; 0: off) from time ``time`` (units 1/omega_M(T0)) or,
    if ``temperature`` is set, from the first moment T/T0 reaches it."""

    target: float
    time: float = 0.0
    temperature: float | None = None


def _piece(item, k: int) -> DrivePiece:
    """One piece from (start, target), 'START:TARGET' or an object with target/time/temperature."""
    if hasattr(item, "target"):
        temp = getattr(item, "temperature", None)
        start = f"T={temp}" if temp is not None else getattr(item, "time", 0.0)
        target = item.target
    elif isinstance(item, str):
        if ":" not in item:
            raise ParameterError(f"schedule piece {k + 1} must read START:TARGET, got {item!r}")
        start, target = item.split(":", 1)
    else:
        try:
            start, target = item
        except (TypeError, ValueError):
            raise ParameterError(f"schedule piece {k + 1} must be (start, target), got {item!r}") from None
    target = _finite_float("schedule target temperature", target)
    if target < 0:
        raise ParameterError(f"schedule target temperature must be >= 0 (0: drive off), got {target:g}")
    start = str(start).strip()
    if start.upper().startswith("T="):
        temp = _finite_float("schedule event temperature", start[2:])
        if temp <= 0:
            raise ParameterError(f"schedule event temperature T must be > 0, got {temp:g}")
        return DrivePiece(target, math.nan, temp)
    when = _finite_float("schedule start time", start)
    if when < 0:
        raise ParameterError(f"schedule start time must be >= 0, got {when:g}")
    return DrivePiece(target, when)


def drive_pieces(schedule=None) -> tuple[DrivePiece, ...]:
    """The pieces of a schedule: None (target 1 from t = 0), text ``"0:0,T=0.5:0.5"``, a list of
    (start, target) with start a time or ``"T=x"``, or of objects with ``target``, ``time`` and
    ``temperature`` (a DSMC schedule's pieces, or the schedule itself through its ``pieces``).
    The first piece starts at 0; start times increase."""
    if schedule is None:
        return (DrivePiece(1.0),)
    schedule = getattr(schedule, "pieces", schedule)
    items = [x for x in schedule.split(",") if x.strip()] if isinstance(schedule, str) else list(schedule)
    if not items:
        raise ParameterError("schedule must have at least one piece START:TARGET")
    pieces = tuple(_piece(x, k) for k, x in enumerate(items))
    starts = [p.time for p in pieces if p.temperature is None]
    if pieces[0].temperature is not None or starts[0] != 0.0:
        raise ParameterError("schedule: the first piece must start at t = 0")
    if any(later <= sooner for sooner, later in zip(starts, starts[1:])):
        raise ParameterError(f"schedule start times must increase, got {', '.join(f'{t:g}' for t in starts)}")
    return pieces


def schedule_key(pieces) -> str:
    return ",".join(f"{'T=%g' % p.temperature if p.temperature is not None else '%g' % p.time}:{p.target:g}"
                    for p in pieces)


class DrivenFlow(CoolingFlow):
    """The right-hand side in t of the driven scaled equation and its Jacobian, on ``op``'s nodes.

    State y = (h_1 .. h_N, ln T, tau, s); d y/dt = a F with a = dtau/dt = exp(ln T / 2) / (2 K_d)
    and F = ((1 - P) R'(h), -2 lambda - 2 gamma* + 2 xi*^2, 1, <nu>), R' = R + xi*^2 N h, N the
    noise term with the penalty for f(L) = 0 in its first row, lambda from the projection P
    (module notes).  :meth:`set_drive` sets the piece's drive.
    """

    def __init__(self, op: CollisionOperator):
        super().__init__(op)
        noise = self.scaling + 0.5 * laplacian_term(op)
        # f(L) = 0, weakly: the penalty sigma h(X) on the outermost node's equation (module notes)
        end = op.basis.matrix(np.array([op.basis.X]))[0]
        noise[0] -= np.max(np.abs(noise[0])) * end
        self.noise = noise
        self.half_kd = 0.5 / collision_prefactor(op.dim)
        self.xi_s = self.gamma_s = 0.0

    def set_drive(self, target: float, gamma_star: float, mu2: float) -> None:
        """The drive holding T_s = ``target`` (0: off): xi*^2 = xi_s T^(-3/2), gamma* = gamma_s T^(-1/2)."""
        self.xi_s = (gamma_star + mu2 / self.op.dim) * target**1.5 if target > 0 else 0.0
        self.gamma_s = gamma_star * math.sqrt(target) if target > 0 else 0.0

    def _parts(self, y: np.ndarray):
        h, lnt = y[: self.n], y[self.n]
        xi2 = self.xi_s * math.exp(-1.5 * lnt)
        gam = self.gamma_s * math.exp(-0.5 * lnt)
        nh = self.noise @ h
        r = self.op.collision(h) + xi2 * nh
        lam, kappa, span, ainv_m = self._multipliers(h, r)
        return h, lnt, xi2, gam, nh, r, lam, kappa, span, ainv_m

    def log_rate(self, y: np.ndarray) -> float:
        """d ln T/dt at y."""
        _h, lnt, xi2, gam, *_rest, lam, _kappa, _span, _ainv = self._parts(y)
        return (-2.0 * lam - 2.0 * gam + 2.0 * xi2) * math.exp(0.5 * lnt) * self.half_kd

    def __call__(self, _t: float, y: np.ndarray) -> np.ndarray:
        h, lnt, xi2, gam, _nh, r, lam, kappa, span, ainv_m = self._parts(y)
        self.kappa_max = max(self.kappa_max, abs(kappa))
        out = np.empty(self.n + 3)
        out[: self.n] = r - span @ (ainv_m @ r)
        out[self.n:] = (-2.0 * lam - 2.0 * gam + 2.0 * xi2, 1.0, self.frequency_mean(h))
        return out * (math.exp(0.5 * lnt) * self.half_kd)

    def jacobian(self, _t: float, y: np.ndarray) -> np.ndarray:
        """d (a F)/d y.  With J0 = dR/dh + xi*^2 N - lambda S - kappa 1 (the cooling flow's, plus the
        noise): dF_h/dh = (1 - P) J0, d(lambda, kappa)/dh = A^-1 M J0; and, with dxi*^2/dlnT =
        -3/2 xi*^2, dgamma*/dlnT = -gamma*/2, dF_h/dlnT = -3/2 xi*^2 (1 - P) N h; d a/d lnT = a/2."""
        op, n = self.op, self.n
        h, lnt, xi2, gam, nh, r, lam, kappa, span, ainv_m = self._parts(y)
        j0 = op.collision_jacobian(h) + xi2 * self.noise - lam * self.scaling - kappa * np.eye(n)
        dmult = ainv_m @ j0
        dmult_t = -1.5 * xi2 * (ainv_m @ nh)
        big = np.zeros((n + 3, n + 3))
        big[:n, :n] = j0 - span @ dmult
        big[:n, n] = -1.5 * xi2 * nh - span @ dmult_t
        big[n, :n] = -2.0 * dmult[0]
        big[n, n] = -2.0 * dmult_t[0] + gam - 3.0 * xi2
        big[n + 2, :n] = self.m0 * (op.frequency @ h) + (self.m0 * h) @ op.frequency
        fvec = np.concatenate([r - span @ (ainv_m @ r), [-2.0 * lam - 2.0 * gam + 2.0 * xi2, 1.0,
                                                         self.frequency_mean(h)]])
        a = math.exp(0.5 * lnt) * self.half_kd
        big *= a
        big[:, n] += 0.5 * a * fvec
        return big


def _segment(flow: DrivenFlow, t0: float, t1: float, y0: np.ndarray, t_eval: np.ndarray, rtol: float, atol,
             event_ln, turning: bool):
    """One BDF run from (t0, y0) to t1, or to the first time ln T = ``event_ln`` (None: no event).

    Returns (states at the ``t_eval`` reached (columns), end time, end state, event reached,
    turning points [(t, y)])."""
    events = []
    if event_ln is not None:
        def hit(_t, y):
            return y[flow.n] - event_ln
        hit.terminal, hit.direction = True, (-1.0 if y0[flow.n] > event_ln else 1.0)
        events.append(hit)
    if turning:
        def turn(_t, y):
            return flow.log_rate(y)
        events.append(turn)
    # t1 itself is sampled too: the state there starts the next segment
    samples = t_eval if t_eval.size and t_eval[-1] == t1 else np.append(t_eval, t1)
    sol = solve_ivp(flow, (t0, t1), y0, method="BDF", t_eval=samples, rtol=rtol, atol=atol, jac=flow.jacobian,
                    events=events or None)
    if not sol.success:
        raise RuntimeError(f"driven transient integration failed: {sol.message}")
    reached = event_ln is not None and sol.status == 1
    t_end, y_end = (float(sol.t_events[0][0]), sol.y_events[0][0]) if reached else (t1, sol.y[:, -1])
    turns = list(zip(sol.t_events[-1], sol.y_events[-1])) if turning else []
    got = np.asarray(sol.t).size  # an event before the first sample leaves no sample
    ys = sol.y[:, : min(t_eval.size, got)] if got else np.empty((y0.size, 0))
    return ys, t_end, y_end, reached, turns


def _next_stop(pieces, p: int, t: float, top: float):
    """(stop time, event ln T or None, switch now) for the piece after ``p`` at time ``t``."""
    if p + 1 >= len(pieces):
        return top, None, False
    nxt = pieces[p + 1]
    if nxt.temperature is not None:
        return top, math.log(nxt.temperature), False
    return min(top, nxt.time), None, nxt.time <= t


def _run(flow: DrivenFlow, h0: np.ndarray, t_sorted: np.ndarray, pieces, drives, rtol: float, turning: bool):
    """The schedule from t = 0 to the last requested time.

    Returns (states at t_sorted (columns), switch times (NaN: not reached), the states at the
    switches, turning points [(t, y)])."""
    n = flow.n
    y = np.concatenate([h0, [0.0, 0.0, 0.0]])
    # f = exp(-W) h to 1e-4 rtol of its core size, absolutely: h at a tail node is loose by exp(W)
    core = 1e-4 * rtol * np.max(np.abs(h0))
    atol = np.concatenate([core * np.exp(weight(flow.op.basis.c, flow.op.b)), [rtol, rtol, rtol]])
    top = float(t_sorted[-1])
    out = np.empty((n + 3, t_sorted.size))
    switches = np.full(len(pieces) - 1, np.nan)
    at_switch, turns = [], []
    t, p, filled = 0.0, 0, 0
    flow.set_drive(*drives[0])
    while True:
        while filled < t_sorted.size and t_sorted[filled] <= t:  # samples at the current time
            out[:, filled] = y
            filled += 1
        t_stop, event_ln, now = _next_stop(pieces, p, t, top)
        if event_ln is not None and y[n] == event_ln:
            now = True
        if not now:
            if filled == t_sorted.size:
                break
            want = t_sorted[filled:]
            ys, t, y, now, seg_turns = _segment(flow, t, t_stop, y, want[want <= t_stop], rtol, atol, event_ln,
                                                turning)
            turns += seg_turns
            out[:, filled:filled + ys.shape[1]] = ys
            filled += ys.shape[1]
            now = now or (event_ln is None and p + 1 < len(pieces) and t >= pieces[p + 1].time)
        if now:
            p += 1
            switches[p - 1] = t
            at_switch.append(y.copy())
            flow.set_drive(*drives[p])
    return out, switches, at_switch, turns


def _start(initial, op: CollisionOperator):
    """h at op's nodes of ``initial``: None / 'maxwellian', 'a2=X' (X >= 0, two Maxwellians of
    temperatures 1 + (1-p) D and 1 - p D, weights p, 1-p: a2 = p (1-p) D^2, as the DSMC's), or a
    steady solution (anything with h, resolution, weight_b, length: its f~ on op's grid)."""
    if initial is None or (isinstance(initial, str) and initial.strip() == "maxwellian"):
        return maxwellian_start(op)
    if isinstance(initial, str) and initial.strip().startswith("a2="):
        a2 = _finite_float("initial a2", initial.strip()[3:])
        if a2 < 0:
            raise ParameterError("initial: a2 < 0 needs a shell, which the speed grid does not hold; use a2 >= 0")
        p = 0.5 if a2 <= 0.5 else 1.0 / (1.0 + 2.0 * a2)
        delta = math.sqrt(a2 / (p * (1.0 - p)))
        c2 = op.basis.c ** 2
        w = np.log(maxwellian_start(op) * math.pi ** (op.dim / 2)) + c2  # W at the nodes
        return sum(wt * np.exp(w - c2 / temp) / (math.pi * temp) ** (op.dim / 2)
                   for wt, temp in ((p, 1.0 + (1.0 - p) * delta), (1.0 - p, 1.0 - p * delta)))
    if all(hasattr(initial, a) for a in ("h", "resolution", "weight_b", "length")):
        if (initial.resolution == op.res and initial.weight_b == op.b and initial.length == op.length
                and initial.eps == op.eps and initial.dim == op.dim):
            return np.array(initial.h, dtype=float)
        return transferred_start(initial, op)
    raise ParameterError(f"initial must be None, 'maxwellian', 'a2=X' or a steady solution, got {initial!r}")


def _steady_mu2(eps, dim, st, initial, steady) -> float:
    """mu_2 of the driven state's exact steady solution (see :func:`solve_transient_driven`)."""
    if steady is None and getattr(initial, "state", None) == st.name and getattr(initial, "eps", None) == eps \
            and getattr(initial, "friction", None) == st.friction and getattr(initial, "dim", None) == dim:
        steady = initial
    if steady is None:
        from sonine.theory.boltzmann.steady import solve_hcs

        steady = solve_hcs([eps], dim, state=st.name, friction=st.friction)[0]
    elif callable(steady) and not hasattr(steady, "mu2"):
        steady = steady(eps, st.name, st.friction)
    return float(steady.mu2)


@functools.lru_cache(maxsize=4)
def _operator(eps: float, dim: int, res: Resolution) -> CollisionOperator:
    """The collision operator, built once for the run and its step check (the gain tensor dominates)."""
    return CollisionOperator(eps, dim, res)


def _one(eps, dim, res, initial, t_sorted, pieces, drives, rtol, turning):
    """One integration: (op, flow, observables at t_sorted, switch times, a_2 at the switches, turns)."""
    op = _operator(eps, dim, res)
    flow = DrivenFlow(op)
    ys, switches, at_switch, turns = _run(flow, _start(initial, op), t_sorted, pieces, drives, rtol, turning)
    n = op.basis.n
    obs = _observables(op, ys[: n + 2])
    obs["s"] = ys[n + 2].copy()
    obs["collision_frequency"] = np.array([flow.frequency_mean(ys[:n, j]) for j in range(ys.shape[1])]) \
        * np.exp(0.5 * obs["lnT"]) * flow.half_kd
    a2_switch = np.full(switches.size, np.nan)
    if at_switch:
        a2_switch[: len(at_switch)] = _observables(op, np.column_stack(at_switch)[: n + 2])["a2"]
    return op, flow, obs, switches, a2_switch, turns


def _setup(eps, dim, times_t, state, friction, schedule, initial, steady, resolution):
    """Checked (eps, d, state, sorted t, their order, pieces, drives, resolution)."""
    e = check_restitution(eps)
    d = check_dim(dim)
    st = as_state(state, friction)
    if st.is_hcs:
        raise ParameterError("state must be 'white-noise' or 'fokker-planck' (free cooling: solve_transient)")
    t_req = np.asarray(times_t, dtype=float).ravel()
    if t_req.size == 0 or not np.all(np.isfinite(t_req)) or np.any(t_req < 0):
        raise ParameterError("times_t must be a non-empty list of finite times >= 0")
    order = np.argsort(t_req, kind="stable")
    pieces = drive_pieces(schedule)
    mu2 = 0.0 if all(p.target == 0 for p in pieces) else _steady_mu2(e, d, st, initial, steady)
    drives = [(p.target, st.gamma, mu2) for p in pieces]
    res = Resolution.default(d, e) if resolution is None else resolution
    return e, d, st, t_req, order, pieces, drives, res


def solve_transient_driven(eps: float, dim: int, times_t, state="white-noise", friction=None, schedule=None,
                           initial=None, resolution: Resolution | None = None, *, rtol: float = TRANSIENT_RTOL,
                           steady=None, step_check: bool = True, refine_check: bool = False,
                           turning_points: bool = False) -> dict:
    r"""The exact homogeneous transient of a gas driven by white noise or a bath on a drive schedule.

    Solves d_t f = J[f, f] + gamma d_v.(v f) + (xi^2/2) nabla_v^2 f in the scaled variables
    (module notes): d f~/dtau = I[f~, f~] - lambda nabla.(c f~) + xi*^2 (nabla.(c f~) + nabla^2 f~/2),
    d ln T/dtau = -2 lambda - 2 gamma*(T) + 2 xi*^2(T), with each piece's drive
    gamma*(T) = gamma*_s (T_s/T)^(1/2), xi*^2(T) = (gamma*_s + mu_2^s/d) (T_s/T)^(3/2).

    ``times_t``: times t >= 0 in units of the initial Maxwellian mean free time 1/omega_M(T0)
    (any order).  ``state``, ``friction``: 'white-noise' or 'fokker-planck' with gamma*_s >= 0.
    ``schedule``: :func:`drive_pieces` (default: target 1 from t = 0).  ``initial``: None (the
    Maxwellian at T0), 'a2=X' (X >= 0) or a steady solution (an :class:`HCSSolution` of any state:
    the Kovacs protocol starts from the steady white-noise state).  ``steady``: the driven state's
    steady solution whose mu2 sets the drives, or a callable(eps, state, friction) giving it;
    None: ``initial`` where it is that state's solution at this eps, else
    :func:`solve_hcs` at its default resolution and refinement.  ``resolution``: None is
    :meth:`Resolution.default`.  ``step_check``: rerun at rtol/10, ``step_change`` the largest
    change of (ln T, a_2..a_6); ``refine_check``: rerun at ``resolution.refined()``,
    ``refinement_change`` likewise.  ``turning_points``: record where d ln T/dt = 0.
    eps in (0, 1], d = 2, 3.

    Returns a dict of arrays over the requested t: t, s, tau, lnT, T, energy_loss (1 - T/T0),
    a2..a10, collision_frequency (omega/omega_M(T0)), step_change, refinement_change; and
    switch_times (t of each switch, NaN where not reached), switch_step_change, switch_a2,
    turning_t, turning_T, mu2 (the drives'), schedule (text), eps, dim, state, friction,
    seconds, resolution, weight_b, kappa_max.
    """
    e, d, st, t_req, order, pieces, drives, res = _setup(eps, dim, times_t, state, friction, schedule, initial,
                                                         steady, resolution)
    t_sorted = t_req[order]
    start = time.perf_counter()
    op, flow, obs, switches, a2_switch, turns = _one(e, d, res, initial, t_sorted, pieces, drives, rtol,
                                                      turning_points)
    seconds = time.perf_counter() - start
    nan = np.full(t_req.size, np.nan)
    change, refined, switch_change = nan, nan, np.full(switches.size, np.nan)
    if step_check:
        tight = _one(e, d, res, initial, t_sorted, pieces, drives, rtol / 10, False)
        change, switch_change = largest_change(obs, tight[2]), np.abs(tight[3] - switches)
    if refine_check:
        refined = largest_change(obs, _one(e, d, res.refined(), initial, t_sorted, pieces, drives, rtol, False)[2])
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    out = {"t": t_req.copy()}
    for key, values in obs.items():
        out[key] = values[inverse]
    n = op.basis.n
    out.update(T=np.exp(out["lnT"]), energy_loss=-np.expm1(out["lnT"]), step_change=change[inverse],
               refinement_change=refined[inverse], switch_times=switches, switch_step_change=switch_change,
               switch_a2=a2_switch, turning_t=np.array([tp for tp, _y in turns]),
               turning_T=np.array([math.exp(y[n]) for _t, y in turns]), mu2=drives[0][2],
               schedule=schedule_key(pieces),
               eps=e, dim=d, state=st.name, friction=st.friction, seconds=seconds, resolution=res, weight_b=op.b,
               kappa_max=flow.kappa_max)
    return out


def _hump(switches, turns, final: float, n: int):
    """(t after the switch, T/T_f - 1) of the largest turning point of T after the switch (NaN: none)."""
    after = [(tp, math.exp(y[n]) / final - 1.0) for tp, y in turns if np.isfinite(switches[0]) and tp > switches[0]]
    if not after:
        return math.nan, math.nan
    tp, dev = max(after, key=lambda item: abs(item[1]))
    return tp - switches[0], dev


def kovacs_hump(eps: float, dim: int, final: float = 0.5, *, state="white-noise", friction=None, initial=None,
                resolution: Resolution | None = None, rtol: float = TRANSIENT_RTOL, t_after: float = 30.0,
                steady=None, refine_check: bool = True) -> dict:
    r"""The Kovacs hump of the exact solution: from the steady driven state at T0 (``initial``; None:
    :func:`solve_hcs` of ``state``), the drive off until T/T0 = ``final``, then the drive whose steady
    temperature is ``final`` (the schedule ``0:0,T=final:final``), followed for ``t_after`` (units
    1/omega_M(T0)).

    T leaves T_f and returns; the extremum of T/T_f - 1 is a minimum for eps < 1/sqrt(2), a
    maximum above (its sign is that of a_2 at the switch minus the steady a_2).
    Returns a dict: switch_time, hump_time (after the switch), hump (T/T_f - 1 there), kind
    ('minimum' or 'maximum'; None where T has no turning point after the switch), a2_switch,
    a2_steady, and their step changes (rtol/10):
    switch_step_change, hump_step_change, hump_time_step_change, and with ``refine_check`` the
    same under ``resolution.refined()`` (``*_refinement_change``); eps, dim, final, seconds.
    ``final`` in (0, 1); eps in (0, 1), d = 2, 3.
    """
    if not 0.0 < check_restitution(eps) < 1.0:
        raise ParameterError(f"eps must be in (0, 1) for a Kovacs hump (elastic particles show none), "
                             f"got {eps!r}")
    if not 0.0 < float(final) < 1.0:
        raise ParameterError(f"final must be in (0, 1) (T_f / T0 below the start), got {final!r}")
    st = as_state(state, friction)
    if initial is None:
        from sonine.theory.boltzmann.steady import solve_hcs

        initial = solve_hcs([eps], dim, state=st.name, friction=st.friction)[0]
    # free cooling reaches T_f near the Haff time 2 (T0/T_f)^(1/2) d / (1 - eps^2) (units 1/omega_M(T0))
    top = 2.0 * _haff_time(eps, dim, final) + t_after
    schedule = f"0:0,T={final!r}:{final!r}"
    e, d, st, t_req, _order, pieces, drives, res = _setup(eps, dim, [top], st, None, schedule, initial, steady,
                                                          resolution)
    start = time.perf_counter()
    runs = {"base": _one(e, d, res, initial, t_req, pieces, drives, rtol, True)}
    seconds = time.perf_counter() - start
    runs["step"] = _one(e, d, res, initial, t_req, pieces, drives, rtol / 10, True)
    if refine_check:
        runs["refinement"] = _one(e, d, res.refined(), initial, t_req, pieces, drives, rtol, True)
    found = {k: (r[3][0], r[4][0], *_hump(r[3], r[5], final, r[0].basis.n)) for k, r in runs.items()}
    sw, a2s, ht, hv = found["base"]
    out = {"eps": e, "dim": d, "final": float(final), "switch_time": sw, "hump_time": ht, "hump": hv,
           "kind": None if not np.isfinite(hv) else "minimum" if hv < 0 else "maximum", "a2_switch": a2s,
           "a2_steady": float(initial.a(2)),
           "seconds": seconds}
    for k in [k for k in runs if k != "base"]:
        o_sw, _a, o_ht, o_hv = found[k]
        out.update({f"switch_{k}_change": abs(o_sw - sw), f"hump_{k}_change": abs(o_hv - hv),
                    f"hump_time_{k}_change": abs(o_ht - ht)})
    return out


def _haff_time(eps: float, dim: int, final: float) -> float:
    """t at which Haff's law from a Maxwellian at T0 reaches ``final`` T0: tau0 ((T0/T)^(1/2) - 1),
    tau0 = 2 d / (1 - eps^2) (units 1/omega_M(T0))."""
    return 2.0 * dim / (1.0 - eps * eps) * (1.0 / math.sqrt(final) - 1.0)
