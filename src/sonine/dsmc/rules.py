r"""Collision rules: the only place where a collision model's post-collision velocities are computed.

A rule has two faces, both pure ``@njit`` functions that update rows i and j of the
velocity array in place and return the partners' new |v|^2:

* ``scatter(v, i, j, g2, gx, gy, gz, params, three, s0, s1, s2, s3)`` draws the
  collision direction e from its exact conditional law p(e) ~ Theta(g.e) |g.e| given the
  relative velocity g = v_i - v_j (g2 = |g|^2) and applies the rule; it returns
  (|v_i'|^2, |v_j'|^2, s0, s1, s2, s3), the last four the xoshiro256++ state.  The
  ``fast`` backend and the driven kernels use it: their pair is accepted with
  probability ~ |g|, so the law of e carries the rest of the rate.
* ``along(v, i, j, e, ge, params)`` applies the rule for a given unit vector e with
  ge = g.e > 0 or < 0 (the ``reference`` backend draws e uniformly and accepts with
  probability |g.e| / g_max); it returns (|v_i'|^2, |v_j'|^2).

``params`` is the tuple of floats of :meth:`sonine.models.CollisionModel.params`.

Smooth hard spheres and disks, constant restitution eps (eq:eps):

    v_i' = v_i - (1+eps)/2 (g.e) e,    v_j' = v_j + (1+eps)/2 (g.e) e,

params = ((1+eps)/4, (1+eps)/2).  Momentum is conserved and (1-eps^2)/4 (g.e)^2 of kinetic
energy (unit masses) is lost.  With e from Theta(g.e) |g.e|:

* d = 3: the elastic post-collision direction sigma = g'/|g| is uniform on the sphere
  (isotropic hard-sphere scattering), so v_i' = v_i + (1+eps)/4 (|g| sigma - g); sigma by
  Marsaglia's method (no trigonometry, no division).  This holds for a rule whose normal
  factor does not depend on g.e; a model whose restitution depends on the impact velocity
  needs e itself.
* d = 2: hard-disk scattering is not isotropic; with e = cos(t) g^ + sin(t) g^perp and
  density ~ cos(t) on (-pi/2, pi/2), s = sin(t) is uniform on (-1, 1), so
  (g.e) e = (1-s^2) g + s sqrt(1-s^2) g^perp.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._jit import njit
from sonine.dsmc.rng import next_u64, to_unit

__all__ = ["smooth_along", "smooth_scatter"]

_S32 = np.uint64(32)
_MASK32 = np.uint64(0xFFFFFFFF)
_INV32 = 1.0 / 4294967296.0  # 2^-32


@njit(inline="always")
def marsaglia_pair(s0, s1, s2, s3):
    """(x, y, q = x^2 + y^2 < 1, rng): a uniform point of the unit disk from 32-bit halves of one word
    each try (Marsaglia 1972); (2 sqrt(1-q) x, 2 sqrt(1-q) y, 1-2q) is then uniform on the sphere."""
    while True:
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        x = 2.0 * (np.float64(w >> _S32) + 0.5) * _INV32 - 1.0
        y = 2.0 * (np.float64(w & _MASK32) + 0.5) * _INV32 - 1.0
        q = x * x + y * y
        if q < 1.0:
            return x, y, q, s0, s1, s2, s3


@njit(inline="always")
def smooth_scatter(v, i, j, g2, gx, gy, gz, params, three, s0, s1, s2, s3):
    """Smooth spheres/disks, constant eps: e from its exact conditional law, then (eq:eps).

    params = ((1+eps)/4, (1+eps)/2).  Returns (|v_i'|^2, |v_j'|^2, rng).
    """
    if three:
        x, y, q, s0, s1, s2, s3 = marsaglia_pair(s0, s1, s2, s3)
        alpha = params[0]
        g = math.sqrt(g2)
        f = 2.0 * math.sqrt(1.0 - q) * g
        dx = alpha * (f * x - gx)
        dy = alpha * (f * y - gy)
        dz = alpha * (g * (1.0 - 2.0 * q) - gz)
        ax = v[i, 0] + dx
        ay = v[i, 1] + dy
        az = v[i, 2] + dz
        bx = v[j, 0] - dx
        by = v[j, 1] - dy
        bz = v[j, 2] - dz
        v[i, 0] = ax
        v[i, 1] = ay
        v[i, 2] = az
        v[j, 0] = bx
        v[j, 1] = by
        v[j, 2] = bz
        return ax * ax + ay * ay + az * az, bx * bx + by * by + bz * bz, s0, s1, s2, s3
    w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
    beta = params[1]
    s = 2.0 * to_unit(w) - 1.0
    c2 = 1.0 - s * s
    cs = s * math.sqrt(c2)
    dx = beta * (c2 * gx - cs * gy)
    dy = beta * (c2 * gy + cs * gx)
    ax = v[i, 0] - dx
    ay = v[i, 1] - dy
    bx = v[j, 0] + dx
    by = v[j, 1] + dy
    v[i, 0] = ax
    v[i, 1] = ay
    v[j, 0] = bx
    v[j, 1] = by
    return ax * ax + ay * ay, bx * bx + by * by, s0, s1, s2, s3


@njit(inline="always")
def smooth_along(v, i, j, e, ge, params):
    """Smooth spheres/disks, constant eps, along the given unit vector e (ge = g.e): (eq:eps).

    params = ((1+eps)/4, (1+eps)/2).  Returns (|v_i'|^2, |v_j'|^2).
    """
    d = v.shape[1]
    beta = params[1]
    vi2 = 0.0
    vj2 = 0.0
    for a in range(d):
        dv = beta * ge * e[a]
        v[i, a] -= dv
        v[j, a] += dv
        vi2 += v[i, a] * v[i, a]
        vj2 += v[j, a] * v[j, a]
    return vi2, vj2
