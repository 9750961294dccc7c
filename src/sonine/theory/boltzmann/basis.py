r"""The discretisation of the exact Boltzmann solver: the weight, the speed domain, h's basis, quadratures.

f(c) = exp(-W(c)) h(c^2),  W(c) = b (sqrt(c^2 + b^2/4) - b/2):

Gaussian in the core and exponential (rate b) in the tail, so h is smooth and O(1) out to the
end L of the speed domain, W(L) = ``weight_cut``; f = 0 beyond L.  h is a polynomial in
x = c^2 given by its values at N Chebyshev points of [0, L^2] (the even Chebyshev polynomials
in c on [-L, L]).  The speed quadratures are composite Gauss-Legendre rules on panels.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from sonine._validate import ParameterError, check_dim, check_positive
from sonine.theory.boltzmann import _kernels as kern
from sonine.theory.predictions import a2_van_noije_ernst, cooling_rate

__all__ = [
    "BETA1",
    "GRADE",
    "ChebyshevBasis",
    "Resolution",
    "c_weight_prime",
    "evaluate_f",
    "gauss_legendre",
    "graded_edges",
    "panel_rule",
    "speed_at_weight",
    "SpeedGrid",
    "speed_pairs",
    "sphere_surface",
    "weight",
    "weight_exponent",
]

#: beta1 of the collision frequency nu(c) = beta1 Int d^dc2 f(c2) |c - c2|, per dimension
BETA1 = {3: math.pi, 2: 2.0}

#: offsets of the graded speed panels from a point where an integrand is not smooth
GRADE = (1e-3, 1e-2, 0.05, 0.15, 0.4, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)


def sphere_surface(d: int) -> float:
    """Omega_d, the surface of the unit sphere S^{d-1}: 2 pi^{d/2} / Gamma(d/2)."""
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
        """A file-name-safe label of the resolution (its five fields)."""
        return f"n{self.nodes}-r{self.radial}-a{self.angular}-p{self.panel:g}-w{self.weight_cut:g}"


def weight_exponent(eps: float, dim: int) -> float:
    """b of the weight W: b = d beta1 / mu_2 (eq:tail) with the mu_2 of the linear a2 (van Noije & Ernst).

    An estimate of the tail exponent, so that h = f exp(W) stays O(1) in the tail; inf at eps = 1
    (W = c^2, the Maxwellian's).  eps in (0, 1], d = 2, 3.
    """
    if eps >= 1.0:
        return math.inf
    a2 = float(a2_van_noije_ernst(eps, dim))
    return dim * BETA1[dim] / float(cooling_rate(eps, dim, a2))


def speed_at_weight(cut: float, b: float) -> float:
    """The speed L with W(L) = cut: sqrt(cut + cut^2/b^2)."""
    return math.sqrt(cut + (cut / b) ** 2) if math.isfinite(b) else math.sqrt(cut)


def weight(c, b):
    """W(c) = b (sqrt(c^2 + b^2/4) - b/2), written as b c^2 / (sqrt(c^2 + b^2/4) + b/2); c^2 for b = inf."""
    c = np.asarray(c, dtype=float)
    if not math.isfinite(b):
        return c * c
    beta = 0.5 * b
    return b * c * c / (np.sqrt(c * c + beta * beta) + beta)


def c_weight_prime(c, b):
    """c W'(c) = b c^2 / sqrt(c^2 + b^2/4); 2 c^2 for b = inf."""
    c = np.asarray(c, dtype=float)
    if not math.isfinite(b):
        return 2 * c * c
    return b * c * c / np.sqrt(c * c + 0.25 * b * b)


@functools.lru_cache(maxsize=64)
def gauss_legendre(n: int):
    """Gauss-Legendre nodes and weights on [-1, 1] (cached, read-only)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def panel_rule(edges: np.ndarray, n: int):
    """Composite Gauss-Legendre nodes and weights, ``n`` points on each interval of ``edges``."""
    x, w = gauss_legendre(n)
    lo, hi = edges[:-1, None], edges[1:, None]
    half = 0.5 * (hi - lo)
    return (0.5 * (hi + lo) + half * x).ravel(), (half * w).ravel()


def graded_edges(start: float, stop: float, offsets) -> np.ndarray:
    """Panel edges on [start, stop], graded towards ``start`` by the ``offsets`` that fall inside."""
    pts = [start] + [start + o for o in offsets if start < start + o < stop] + [stop]
    return np.array(pts)


class ChebyshevBasis:
    """h as a polynomial in x = c^2 on [0, X = L^2] from its values at Chebyshev points (first kind)."""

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


class SpeedGrid:
    """The speed domain of one (eps, d, resolution): the weight exponent b, the end L, h's basis
    and the moment rule (composite Gauss-Legendre on panels of [0, L]).

    ``b`` None: :func:`weight_exponent`.  Int psi(c) f(c) d^dc = moment_vector(psi) @ h.
    """

    def __init__(self, eps: float, dim: int, resolution: Resolution, b: float | None = None):
        self.eps, self.dim, self.res = float(eps), int(dim), resolution
        self.b = weight_exponent(self.eps, self.dim) if b is None else float(b)
        self.length = speed_at_weight(resolution.weight_cut, self.b)
        self.basis = ChebyshevBasis(resolution.nodes, self.length)
        n_panels = max(1, int(math.ceil(self.length / resolution.panel)))
        self.qc, self.qw = panel_rule(np.linspace(0.0, self.length, n_panels + 1), resolution.radial)
        self._moment_rows = self.basis.matrix(self.qc**2) * (
            (sphere_surface(self.dim) * self.qw * self.qc ** (self.dim - 1) * np.exp(-weight(self.qc, self.b)))[:, None]
        )

    def moment_vector(self, psi) -> np.ndarray:
        """m with Int psi(c) f(c) d^dc = m @ h (composite Gauss-Legendre on [0, L])."""
        return np.asarray(psi(self.qc), dtype=float) @ self._moment_rows


def evaluate_f(h, n, length, b, c):
    """f(c) = exp(-W(c)) h(c^2) from h at the ``n`` nodes of [0, length^2]; zero beyond ``length``."""
    c = np.asarray(c, dtype=float)
    basis = ChebyshevBasis(n, length)
    flat = c.ravel()
    inside = np.abs(flat) <= length
    out = np.zeros(flat.shape)
    if inside.any():
        ci = flat[inside]
        out[inside] = np.exp(-weight(ci, b)) * basis.values(h, ci * ci)
    return out.reshape(c.shape)


def speed_pairs(length: float, radial: int, panel: float, half: bool = False):
    """Speed pairs (c1, c2, weight) for Int Int dc1 dc2 on [0, length]^2, c2 split at c1 (K is not smooth there).

    ``half``: for an integrand symmetric in (c1, c2), only the pairs with c2 in c1's own panel
    (split at c1) and, with weight doubled, those with c2 in a later panel.  The pairs left out
    are exactly the mirror images (c2, c1) of the doubled ones: a panel that does not hold c1 is
    not split, so its nodes are the outer nodes themselves.
    """
    n_panels = max(1, int(math.ceil(length / panel)))
    edges = np.linspace(0.0, length, n_panels + 1)
    q1, w1 = panel_rule(edges, radial)
    c1s, c2s, ws = [], [], []
    for idx, (a, wa) in enumerate(zip(q1, w1)):
        if half:
            p = idx // radial
            own, wown = panel_rule(np.array([edges[p], a, edges[p + 1]]), radial)
            later, wlater = panel_rule(edges[p + 1:], radial) if p + 1 < n_panels else (np.empty(0), np.empty(0))
            q2, w2 = np.concatenate([own, later]), np.concatenate([wown, 2.0 * wlater])
        else:
            inner = np.unique(np.concatenate([edges, [a]]))
            q2, w2 = panel_rule(inner, radial)
        c1s.append(np.full(q2.size, a))
        c2s.append(q2)
        ws.append(wa * w2)
    return np.concatenate(c1s), np.concatenate(c2s), np.concatenate(ws)
