r"""Named predictions of kinetic theory for the homogeneous states, d = 2 and 3.

The cooling state (hcs) is the default; the a2 and a2-a3 theories also take a
driven ``state`` ("white-noise", "fokker-planck" with ``friction`` gamma* >= 0),
whose moment closure ((S8), :func:`sonine.theory.states.closure`)
replaces (eq:mu2mup) in the very same equations.

All functions are vectorised over ``eps`` (restitution in (0, 1], or [0, 1]
where stated) and return plain floats/arrays.  Conventions: reduced speed
c = v / sqrt(2T/m), f = phi [1 + sum a_p S_p(c^2)] (eq:Sonexp), a_1 = 0.
At eps = 1 the Maxwellian is the exact solution: every coefficient is exactly 0
there and the tail exponent is infinite.

The coefficients of the paper's linear forms (eq:mu4lin, eq:T2) are taken from
the exact evaluator :mod:`sonine.theory.collision`, which confirms mu_2, T1,
T2, D1 as printed and corrects T3, D2 and B.
"""

from __future__ import annotations

import numpy as np
from scipy.special import gammaln

from sonine._validate import ParameterError, check_dim, check_positive
from sonine.theory.collision import collision_matrix, collision_prefactor
from sonine.theory.hierarchy import _System, moment_rows, newton, solve_hierarchy, solve_linearised
from sonine.theory.states import HCS, as_state, closure

__all__ = [
    "a2_van_noije_ernst",
    "a2_nonlinear",
    "nonlinear_a2_cubic",
    "a2_a3_closed_form",
    "a2_a3_linear",
    "a2_a3_nonlinear",
    "cooling_rate",
    "tail_exponent",
    "tail_exponent_bp06",
    "theory_table",
    "TABLE_KEYS",
    "STATE_KEYS",
    "a2_linear",
    "a2_linear_closed_form",
    "tail_constant",
    "tail_bath_coefficient",
]

#: Keys of every row of :func:`theory_table` (``order`` adds a2_order_K .. aK_order_K).
TABLE_KEYS = (
    "eps", "dim", "a2_vne", "a2_nonlinear", "a2_bp06", "a3_bp06",
    "a2_bp06_nonlinear", "a3_bp06_nonlinear", "mu2", "tail_b",
)

#: Keys a driven state's rows add to :data:`TABLE_KEYS` (``tail_b`` is None there).
STATE_KEYS = ("state", "friction", "tail_A", "tail_bath_k")


def _eps(eps, allow_zero: bool = True) -> np.ndarray:
    e = np.asarray(eps, dtype=float)
    lower_ok = (e >= 0.0) if allow_zero else (e > 0.0)
    if not np.all(np.isfinite(e) & lower_ok & (e <= 1.0)):
        bound = "[0, 1]" if allow_zero else "(0, 1]"
        raise ParameterError(f"eps (restitution) must lie in {bound}")
    return e


def a2_van_noije_ernst(eps, dim: int = 3):
    r"""Linear a2 with a3 = 0 (van Noije & Ernst 1998):

        a2 = 16 (1 - eps)(1 - 2 eps^2) / [9 + 24 d - eps (41 - 8 d) + 30 eps^2 (1 - eps)].

    It is the p = 4 equation of (eq:mu2mup) with mu_2, mu_4 of (eq:mu4lin) at a3 = 0
    and (eq:c4c6), linearised in a2.  Valid for 0 <= eps <= 1, d = 2, 3.
    """
    d = check_dim(dim)
    e = _eps(eps)
    a2 = 16 * (1 - e) * (1 - 2 * e**2) / (9 + 24 * d - e * (41 - 8 * d) + 30 * e**2 * (1 - e))
    return np.where(e == 1.0, 0.0, a2)


def nonlinear_a2_cubic(eps, dim: int = 3, state=None, friction=None) -> np.ndarray:
    r"""Coefficients (c3, c2, c1, c0) of the non-linear a2 cubic, shape eps.shape + (4,).

    With f = phi (1 + a2 S2): d mu_4 - 4 mu_2 <c^4> = K_d (c3 a2^3 + c2 a2^2 + c1 a2 + c0),
    mu_p = K_d (M_p(0,0) + 2 a2 M_p(0,2) + a2^2 M_p(2,2)) exactly (eq:mupviaDelta) and
    <c^4> = d(d+2)/4 (1 + a2) (eq:c4c6).  In d = 3 it is 3(1+eps)/2048 times
    90(eps-1) a2^3 + (30eps^3 - 30eps^2 + 2001eps - 1873) a2^2
    + (-1920eps^3 + 1920eps^2 - 1088eps + 5184) a2 - 1024(2eps^3 - 2eps^2 - eps + 1)
    (Brilliantov & Poeschel 2000).  For a driven ``state`` the p = 4
    equation is the state's closure (S8): d mu_4 - K_d [(A + B m_2) <c^2>
    + (C + D m_2) <c^4>] with (A, B, C, D) of :func:`sonine.theory.states.closure`
    (white noise: a quadratic, c3 = 0).
    """
    st = as_state(state, friction)
    d = check_dim(dim)
    e = _eps(eps)
    m2 = collision_matrix(2, 2, d, e)
    m4 = collision_matrix(4, 2, d, e)
    if not st.is_hcs:
        return _driven_a2_polynomial(st, d, m2, m4)
    n = d * (d + 2)
    c3 = -n * m2[..., 2, 2]
    c2 = d * m4[..., 2, 2] - n * (m2[..., 2, 2] + 2 * m2[..., 0, 2])
    c1 = 2 * d * m4[..., 0, 2] - n * (2 * m2[..., 0, 2] + m2[..., 0, 0])
    c0 = d * m4[..., 0, 0] - n * m2[..., 0, 0]
    return np.stack([c3, c2, c1, c0], axis=-1)


def _driven_a2_polynomial(state, d, m2, m4) -> np.ndarray:
    """(c3, c2, c1, c0) of the p = 4 equation of a driven state, f = phi (1 + a2 S2)."""
    A, B, C, D = (float(x) for x in closure(state, 4.0, d))
    rows = moment_rows(2, d)
    mu2 = np.stack([m2[..., 0, 0], 2 * m2[..., 0, 2], m2[..., 2, 2]], axis=-1)  # powers a2^0..2
    mu4 = np.stack([m4[..., 0, 0], 2 * m4[..., 0, 2], m4[..., 2, 2]], axis=-1)
    c2m = rows[1, 0]  # <c^2> = d/2, no a2 term
    c4 = (rows[2, 0], rows[2, 2])  # <c^4> = d(d+2)/4 (1 + a2)
    poly = np.zeros(mu2.shape[:-1] + (4,))  # powers a2^0..3
    poly[..., :3] += d * mu4
    poly[..., 0] -= A * c2m + C * c4[0]
    poly[..., 1] -= C * c4[1]
    poly[..., :3] -= B * c2m * mu2 + D * c4[0] * mu2
    poly[..., 1:] -= D * c4[1] * mu2
    return poly[..., ::-1]


def a2_nonlinear(eps, dim: int = 3, state=None, friction=None):
    r"""Non-linear a2 (Brilliantov & Poeschel 2000): the physical root of the cubic.

    The p = 4 equation of (eq:mu2mup) with f = phi (1 + a2 S2), keeping every a2^2
    term of mu_2, mu_4 and of mu_2 <c^4> (see :func:`nonlinear_a2_cubic`).  The
    physical root is the one continuous with the linear a2 (it tends to 0 as
    eps -> 1); it is found by Newton's method from :func:`a2_van_noije_ernst`,
    which lies within 0.02 of it while the other two roots stay beyond |a2| > 1.5.
    Exactly 0 at eps = 1.  Valid for 0 <= eps <= 1.  A driven ``state``: the same
    p = 4 equation with that state's closure, from its linear a2 (:func:`a2_linear`).
    """
    st = as_state(state, friction)
    d = check_dim(dim)
    e = _eps(eps)
    c3, c2, c1, c0 = np.moveaxis(nonlinear_a2_cubic(e, d, st), -1, 0)
    a = np.asarray(a2_van_noije_ernst(e, d) if st.is_hcs else a2_linear(e, d, st), dtype=float)
    for _ in range(50):
        f = ((c3 * a + c2) * a + c1) * a + c0
        df = (3 * c3 * a + 2 * c2) * a + c1
        step = f / df
        a = a - step
        if np.all(np.abs(step) <= 1e-15 * (1 + np.abs(a))):
            break
    return np.where(e == 1.0, 0.0, a)


def a2_a3_closed_form(eps):
    r"""The paper's linear a2-a3 theory in d = 3, (eq:a3lin) with b(eps) of (eq:beps):

        a2 = -16/b (240e^8 - 480e^7 + 3312e^6 - 7424e^5 + 3510e^4 - 364e^3 + 895e^2 + 1934e - 1623),
        a3 = -128/b (80e^8 - 160e^7 + 816e^6 - 1600e^5 + 154e^4 + 1548e^3 - 669e^2 - 386e + 217),
        b  = 2800e^8 - 5600e^7 + 34800e^6 - 84480e^5 - 4410e^4 + 25716e^3 + 112155e^2 - 172458e + 214357.

    Returns (a2, a3).  Valid for 0 <= eps <= 1, d = 3 only.
    """
    e = _eps(eps)
    b = np.polynomial.polynomial.polyval(e, [214357, -172458, 112155, 25716, -4410, -84480, 34800, -5600, 2800])
    p2 = np.polynomial.polynomial.polyval(e, [-1623, 1934, 895, -364, 3510, -7424, 3312, -480, 240])
    p3 = np.polynomial.polynomial.polyval(e, [217, -386, -669, 1548, 154, -1600, 816, -160, 80])
    return -16 * p2 / b, -128 * p3 / b


def a2_linear(eps, dim: int = 3, state=None, friction=None):
    r"""Linear a2 (a3 = 0) of a state: the order-2 linearised hierarchy with its closure.

    hcs: van Noije & Ernst (:func:`a2_van_noije_ernst`); driven states: the p = 4
    equation of the state's closure (S8) linearised in a2, which is
    :func:`a2_linear_closed_form` (checked in the tests).  Exactly 0 at eps = 1.
    """
    st = as_state(state, friction)
    d = check_dim(dim)
    e = _eps(eps)
    if st.is_hcs:
        return a2_van_noije_ernst(e, d)
    a = solve_linearised(e, d, 2, st)[..., 0]
    return np.where(e == 1.0, 0.0, a)


def a2_linear_closed_form(eps, dim: int = 3, friction: float = 0.0):
    r"""The closed form of the linear a2 of the thermostat family (the p = 4 closure (S8), linear in a2):

        a2 = 16 (1-eps)(1-2eps^2) / [73 + 56d - 3eps(35+8d) + 30eps^2(1-eps) + 32 d(d+2) g/(1+eps)],

    g = gamma*/K_d.  friction = 0: white noise (van Noije & Ernst's heated case);
    g = -(1-eps^2)/d gives the hcs a2; g -> infinity gives a2 -> 0.  0 <= eps <= 1.
    """
    d = check_dim(dim)
    e = _eps(eps)
    g = np.asarray(friction, dtype=float) / collision_prefactor(d)
    den = 73 + 56 * d - 3 * e * (35 + 8 * d) + 30 * e**2 * (1 - e) + 32 * d * (d + 2) * g / (1 + e)
    return 16 * (1 - e) * (1 - 2 * e**2) / den


def a2_a3_linear(eps, dim: int = 3, state=None, friction=None):
    r"""The paper's linear a2-a3 theory for any d: returns (a2, a3).

    (eq:mu4lin) with the verified coefficients (exact mu_2, T1..T3, D1..D3; the
    T3, D2, B as corrected by :mod:`sonine.theory.collision`), (eq:c4c6), inserted into (eq:mu2mup)
    for p = 4, 6; the products mu_2 <c^p> expanded and every a2^2, a2 a3, a3^2
    dropped; the 2x2 linear system solved.  Equals (eq:a3lin) for d = 3.
    Exactly 0 at eps = 1.  Valid for 0 <= eps <= 1, d = 2, 3.  A driven ``state``
    uses its closure (S8) in place of (eq:mu2mup).
    """
    a = solve_linearised(_eps(eps), check_dim(dim), 3, as_state(state, friction))
    return a[..., 0], a[..., 1]


def a2_a3_nonlinear(eps, dim: int = 3, state=None, friction=None):
    r"""Non-linear a2-a3 theory: (a2, a3) from the full quadratic mu_2, mu_4, mu_6.

    Solves d mu_p = p mu_2 <c^p> (eq:mu2mup), p = 4, 6, with f = phi(1 + a2 S2 + a3 S3),
    the exact quadratic forms mu_p (eq:mupviaDelta) and the products kept, by
    Newton's method (analytic Jacobian) started from :func:`a2_a3_linear`.  It is
    the order-3 hierarchy of :mod:`sonine.theory.hierarchy`.  NaN where Newton
    does not converge (it does for every eps in [0, 1] in d = 2 and 3).
    Exactly 0 at eps = 1.  A driven ``state``: the same with its closure (S8).
    """
    st = as_state(state, friction)
    d = check_dim(dim)
    e = _eps(eps)
    a0 = np.stack(a2_a3_linear(e, d, st), axis=-1)
    a, ok, _res = newton(_System.build(e, d, 3, st), a0)
    a = np.where(ok[..., None], a, np.nan)
    a = np.where((e == 1.0)[..., None], 0.0, a)
    return a[..., 0], a[..., 1]


def cooling_rate(eps, dim: int = 3, a2=0.0, a3=0.0, *, quadratic: bool = False):
    r"""Reduced cooling rate mu_2 (eq:dTdt, eq:mu4lin):

        mu_2 = K_d (1 - eps^2) (1 + 3 a2/16 + a3/64),   K_d = pi^{d/2} / (sqrt(2 pi) Gamma(d/2)),

    the linear form of (eq:mu4lin), verified exact to first order.  With
    ``quadratic=True`` the full quadratic form in (a2, a3) of (eq:mupviaDelta)
    is used instead.  dT/dt is proportional to -mu_2.  Valid for 0 <= eps <= 1.
    """
    d = check_dim(dim)
    e = _eps(eps)
    a2 = np.asarray(a2, dtype=float)
    a3 = np.asarray(a3, dtype=float)
    if not quadratic:
        return collision_prefactor(d) * (1 - e**2) * (1 + 3 * a2 / 16 + a3 / 64)
    shape = np.broadcast_shapes(e.shape, a2.shape, a3.shape)
    a = np.zeros(shape + (4,))
    a[..., 0], a[..., 2], a[..., 3] = 1.0, a2, a3
    m2 = collision_matrix(2, 3, d, np.broadcast_to(e, shape))
    return collision_prefactor(d) * np.einsum("...k,...kl,...l->...", a, m2, a)


def tail_exponent(eps, dim: int = 3, mu2=None):
    r"""Exponent b of the high-energy tail f ~ B exp(-b c), (eq:tail):

        b = pi^{(d-1)/2} d / (Gamma((d+1)/2) mu_2).

    ``mu2`` defaults to the Maxwellian cooling rate K_d (1 - eps^2), which gives
    b = 3 pi / (sqrt(2 pi)(1 - eps^2)) in d = 3.  Infinite at eps = 1 (no tail).
    Valid for 0 <= eps <= 1.
    """
    d = check_dim(dim)
    e = _eps(eps)
    mu = cooling_rate(e, d) if mu2 is None else np.asarray(mu2, dtype=float)
    pref = np.exp(0.5 * (d - 1) * np.log(np.pi) - gammaln(0.5 * (d + 1))) * d
    with np.errstate(divide="ignore"):
        b = pref / mu
    return np.where(e == 1.0, np.inf, b)


def tail_exponent_bp06(eps, dim: int = 3):
    r"""Tail exponent (eq:tail) with the mu_2 of the linear a2-a3 theory (eq:a3lin, eq:mu4lin).

    b = pi^{(d-1)/2} d / (Gamma((d+1)/2) mu_2(a2, a3)), mu_2 = :func:`cooling_rate` at
    (a2, a3) = :func:`a2_a3_linear`.  Infinite at eps = 1.
    """
    d = check_dim(dim)
    e = _eps(eps)
    a2, a3 = a2_a3_linear(e, d)
    return tail_exponent(e, d, mu2=cooling_rate(e, d, a2, a3))


def tail_constant(eps, dim: int = 3, mu2=None):
    r"""Constant A of the white-noise tail f ~ exp(-A c^(3/2)):

        A = (2/3) sqrt(2 d beta1 / mu_2),   d beta1 = pi^{(d-1)/2} d / Gamma((d+1)/2),

    (beta1 = pi in d = 3, 2 in d = 2).  ``mu2`` defaults to the Maxwellian K_d (1 - eps^2),
    giving A = 1.8282 / sqrt(1 - eps^2) in d = 3.  Infinite at eps = 1.  0 <= eps <= 1.
    """
    d = check_dim(dim)
    e = _eps(eps)
    mu = cooling_rate(e, d) if mu2 is None else np.asarray(mu2, dtype=float)
    pref = np.exp(0.5 * (d - 1) * np.log(np.pi) - gammaln(0.5 * (d + 1))) * d
    with np.errstate(divide="ignore"):
        a = (2.0 / 3.0) * np.sqrt(2.0 * pref / mu)
    return np.where(e == 1.0, np.inf, a)


def tail_bath_coefficient(eps, dim: int = 3, friction: float = 0.0, mu2=None):
    r"""The bath's tail f ~ exp(-k c^2): k = gamma* / xi*^2 = gamma* / (gamma* + mu_2/d) = T / T_b.

    At large c the friction and the noise dominate the collisions, so the tail is the
    bath's Maxwellian; k follows from the p = 2 case of the closure (S8).
    ``mu2`` defaults to the Maxwellian K_d (1 - eps^2).  friction = 0 (white noise): k = 0,
    the tail is then exp(-A c^(3/2)) (:func:`tail_constant`).  At eps = 1, k = 1.
    """
    d = check_dim(dim)
    e = _eps(eps)
    g = check_positive(friction, "friction", allow_zero=True)
    mu = cooling_rate(e, d) if mu2 is None else np.asarray(mu2, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = g / (g + mu / d)
    return np.where(e == 1.0, 1.0, k) if g > 0 else np.zeros_like(mu)


def _py(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def theory_table(eps, dim: int = 3, order: int | None = None, state=None, friction=None) -> list[dict]:
    r"""One dict per eps with the paper's theories (keys :data:`TABLE_KEYS`).

    ``a2_vne``: (van Noije & Ernst); ``a2_nonlinear``: cubic root;
    ``a2_bp06``, ``a3_bp06``: the linear a2-a3 theory (eq:a3lin);
    ``a2_bp06_nonlinear``, ``a3_bp06_nonlinear``: its non-linear variant;
    ``mu2``: reduced cooling rate (eq:mu4lin) of the linear a2-a3 theory;
    ``tail_b``: (eq:tail) with the Maxwellian mu_2 (None at eps = 1).
    With ``order=K`` (2 <= K <= 10) also ``a2_order_K`` .. ``aK_order_K``, the
    non-linear hierarchy of :func:`sonine.theory.hierarchy.solve_hierarchy`
    (None where the branch does not exist).  eps in (0, 1].

    A driven ``state`` (white noise, the Fokker-Planck bath) gives the same keys with that state's
    theories (``a2_vne``: its linear a2; ``a2_nonlinear``: its non-linear a2;
    ``*_bp06*``: its a2-a3 theories; ``mu2``: the collisional cooling rate of its
    linear a2-a3 theory) and adds :data:`STATE_KEYS`: ``state``, ``friction``,
    ``tail_A`` (white noise: A of exp(-A c^(3/2)) with the mu2 of its a2-a3 theory),
    ``tail_bath_k`` (bath: k of exp(-k c^2)); ``tail_b`` and the keys that do not
    apply are None.  The hcs rows are exactly as they were (no state keys).
    """
    st = as_state(state, friction)
    d = check_dim(dim)
    e = np.atleast_1d(_eps(eps, allow_zero=False)).astype(float)
    if e.ndim != 1:
        raise ParameterError("eps must be a value or a one-dimensional list")
    b2, b3 = a2_a3_linear(e, d, st)
    n2, n3 = a2_a3_nonlinear(e, d, st)
    mu2 = cooling_rate(e, d, b2, b3)
    columns = {
        "a2_vne": a2_linear(e, d, st), "a2_nonlinear": a2_nonlinear(e, d, st), "a2_bp06": b2, "a3_bp06": b3,
        "a2_bp06_nonlinear": n2, "a3_bp06_nonlinear": n3,
    }
    tail = tail_exponent(e, d) if st.is_hcs else None
    tail_a = tail_constant(e, d, mu2=np.where(e == 1.0, 1.0, mu2)) if st.name == "white-noise" else None
    tail_k = tail_bath_coefficient(e, d, st.friction, mu2=mu2) if st.name == "fokker-planck" else None
    extra = {}
    if order is not None:
        sol = solve_hierarchy(e, d, order, state=st)
        for k in range(2, sol.order + 1):
            extra[f"a{k}_order_{sol.order}"] = np.where(sol.valid, sol.coefficient(k), np.nan)
    rows = []
    for i, x in enumerate(e):
        row = {"eps": float(x), "dim": d}
        for key, col in columns.items():
            row[key] = 0.0 if x == 1.0 else _py(col[i])
        row["mu2"] = _py(mu2[i])
        row["tail_b"] = None if (tail is None or x == 1.0) else _py(tail[i])
        for key, col in extra.items():
            row[key] = _py(col[i])
        if not st.is_hcs:
            row["state"] = st.name
            row["friction"] = st.friction
            row["tail_A"] = None if (tail_a is None or x == 1.0) else _py(tail_a[i])
            row["tail_bath_k"] = None if tail_k is None else _py(tail_k[i])
        rows.append(row)
    return rows
