r"""Compiled quadrature kernels of the exact Boltzmann solver (:mod:`sonine.theory.boltzmann`).

Pure ``@njit`` functions over arrays and scalars: they fill arrays the caller
passes and hold no state.  Notation: the impact direction e, normal components
a_i = c_i.e, u = a2 - a1 > 0 for an approaching pair, a1' = a1 + k u,
a2' = a2 - k u with the normal restitution factor k (k = (1+eps)/2 for a
constant restitution eps; the caller passes k, from
:func:`sonine.theory.boltzmann.rule.restitution_factor`); the weight
W(c) = b (sqrt(c^2 + b^2/4) - b/2), f = exp(-W) h.

Gain (push-forward form, any d).  Fix e.  A collision changes only particle
1's normal component, a1' = (1-k) a1 + k a2, so the density of post-collision
velocities (a', rho) (rho: the unchanged perpendicular part) is

    q(a', rho) = k^-2 Int_0^inf dt  t f(sqrt((a'-t)^2 + rho^2)) g(a' + (1-k) t / k),

t = a' - a1 = k u, where g(a) = Int d^{d-1}rho2 f(sqrt(a^2 + rho2^2)) is the
one-dimensional marginal of f along e.  Q+(s) is the average of q over the
direction of e: 2 pi Int_{-1}^{1} dmu q(s mu, s sqrt(1-mu^2)) in d = 3 and
2 Int_0^pi dtheta q(s cos, s sin) in d = 2.  The integrand is analytic in
(mu or theta, t) on the panels used, so Gauss-Legendre converges spectrally;
no pre-collision (1/eps^2) map is needed and nothing stiffens as eps -> 0.
Every product f g is multiplied by exp(W(s)): since the post-collision energy
s^2 <= c1^2 + a2^2 and W(sqrt(x+y)) <= W(sqrt x) + W(sqrt y), the scaled
integrand never overflows, and an equation at speed s is O(1) however deep in
the tail s lies.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._jit import njit

# t-panel offsets from max(a', 0): the integrand peaks at t = a' (slowest pre-collision speed)
T_OFFSETS = np.array([-4.0, -1.5, 0.0, 1.5, 4.0, 9.0, 20.0, 45.0])
#: contributions below exp(-PRUNE) of the scaled integrand are dropped (round-off level)
PRUNE = 38.0


@njit
def weight(c, b):
    """W(c) = b (sqrt(c^2 + b^2/4) - b/2), written without cancellation; W = c^2 for b = inf."""
    if not math.isfinite(b):
        return c * c
    beta = 0.5 * b
    return b * c * c / (math.sqrt(c * c + beta * beta) + beta)


@njit
def gain_points(s, k, dim, length, b, ang_x, ang_w, gl_x, gl_w, offsets, prune, c1sq, a2sq, wts):
    """Quadrature points of exp(W(s)) Q+(s): fills c1^2, a2^2 and weights; returns their number.

    Q+(s) exp(W(s)) = sum_i wts[i] h(c1sq[i]) r(a2sq[i]) with h = f exp(W) and r = g exp(W)
    (see the module docstring).  ``ang_x, ang_w``: the angular rule (mu on [-1, 1] for d = 3,
    theta on [0, pi] for d = 2) including the factor of the average over e; ``gl_x, gl_w``:
    a Gauss-Legendre rule on [-1, 1] used on every t-panel.  f and g vanish beyond ``length``.
    ``k``: the normal restitution factor, 0 < k <= 1.
    """
    ws = weight(s, b)
    count = 0
    nq = gl_x.size
    edges = np.empty(offsets.size + 2)
    for ia in range(ang_x.size):
        if dim == 3:
            mu = ang_x[ia]
            ap = s * mu
            rho2 = s * s * (1.0 - mu * mu)
        else:
            th = ang_x[ia]
            ap = s * math.cos(th)
            rho2 = (s * math.sin(th)) ** 2
        if rho2 >= length * length:
            continue
        tmax = ap + math.sqrt(length * length - rho2)
        if k < 1.0:
            tmax = min(tmax, (length - ap) * k / (1.0 - k))
        if tmax <= 0.0:
            continue
        base = max(ap, 0.0)
        ne = 0
        edges[ne] = 0.0
        ne += 1
        for j in range(offsets.size):
            e = base + offsets[j]
            if e > edges[ne - 1] + 1e-12 and e < tmax - 1e-12:
                edges[ne] = e
                ne += 1
        edges[ne] = tmax
        ne += 1
        for p in range(ne - 1):
            lo = edges[p]
            hi = edges[p + 1]
            half = 0.5 * (hi - lo)
            mid = 0.5 * (hi + lo)
            for q in range(nq):
                t = mid + half * gl_x[q]
                x1 = (ap - t) ** 2 + rho2
                a2 = ap + (1.0 - k) * t / k
                if x1 >= length * length or abs(a2) >= length:
                    continue
                expo = ws - weight(math.sqrt(x1), b) - weight(abs(a2), b)
                if expo < -prune:
                    continue
                c1sq[count] = x1
                a2sq[count] = a2 * a2
                wts[count] = ang_w[ia] * half * gl_w[q] * t / (k * k) * math.exp(expo)
                count += 1
    return count


@njit
def weak_moment_kernel_d3(c1, c2, k, powers, gl_x, gl_w, out):
    r"""K_psi(c1, c2) for psi = c^p (p even, ascending in ``powers``), d = 3, by the exact 1-D reduction.

    K = 1/(4 c1 c2) Int_0^{c1+c2} du { [Psi(x1)]_{lo}^{hi}/(2k) - [Psi(x2)]_{lo}^{hi}/(2k)
        - u (hi - lo) (psi(c1) + psi(c2)) },

    Psi(x) = x^{p/2+1}/(p/2+1) the antiderivative of psi in energy, x1 = c1^2 + 2k u a1 + k^2 u^2,
    x2 = c2^2 - 2k u (a1 + u) + k^2 u^2, a1 in [max(-c1, -c2-u), min(c1, c2-u)] (k: the normal restitution factor).
    The integrand is a polynomial in u on [0, |c1-c2|] and on [|c1-c2|, c1+c2]: Gauss-Legendre
    with len(gl_x) >= (p+4)/2 points is exact there.  ``out`` has shape (len(c1), len(powers)).
    """
    nq = gl_x.size
    nt = out.shape[1]
    scratch = np.empty(nt)
    p1h = np.empty(nt)
    p1l = np.empty(nt)
    p2h = np.empty(nt)
    p2l = np.empty(nt)
    ta = np.empty(nt)
    tb = np.empty(nt)
    for i in range(c1.size):
        a = c1[i]
        bb = c2[i]
        split = abs(a - bb)
        _energy_tests(a * a, powers, ta, scratch)
        _energy_tests(bb * bb, powers, tb, scratch)
        for j in range(nt):
            out[i, j] = 0.0
        for piece in range(2):
            lo_u = 0.0 if piece == 0 else split
            hi_u = split if piece == 0 else a + bb
            if hi_u <= lo_u:
                continue
            half = 0.5 * (hi_u - lo_u)
            mid = 0.5 * (hi_u + lo_u)
            for q in range(nq):
                u = mid + half * gl_x[q]
                lo = max(-a, -bb - u)
                hi = min(a, bb - u)
                if hi <= lo:
                    continue
                _energy_tests(a * a + 2 * k * u * hi + k * k * u * u, powers, scratch, p1h)
                _energy_tests(a * a + 2 * k * u * lo + k * k * u * u, powers, scratch, p1l)
                _energy_tests(bb * bb - 2 * k * u * (hi + u) + k * k * u * u, powers, scratch, p2h)
                _energy_tests(bb * bb - 2 * k * u * (lo + u) + k * k * u * u, powers, scratch, p2l)
                wq = half * gl_w[q]
                span = u * (hi - lo)
                for j in range(nt):
                    gain = (p1h[j] - p1l[j] - p2h[j] + p2l[j]) / (2 * k)
                    out[i, j] += wq * (gain - span * (ta[j] + tb[j]))
        for j in range(nt):
            out[i, j] /= 4.0 * a * bb


@njit
def _energy_tests(x, tx, psi, big_psi):
    """psi_j = x^{p/2} for the ascending even p in ``tx`` and an antiderivative (in energy x = c^2)
    Psi_j = x^{p/2+1} / (p/2+1) at x."""
    _even_powers(x, tx, psi)
    for j in range(psi.size):
        big_psi[j] = psi[j] * x / (0.5 * tx[j] + 1.0)


@njit
def _angle_pieces(a, bb, dim, lo_out, hi_out):
    """Outer cosine-variable pieces on which the inner range of the approaching-pair
    condition a2 > a1 is smooth; returns their number (see :func:`weak_kernel_values`)."""
    n = 0
    top = math.pi if dim == 2 else 1.0
    if bb < a:
        r = bb / a
        if dim == 3:
            # mu1 < -r: all mu2; -r < mu1 < r: mu2 > a mu1 / bb; mu1 > r: none
            lo_out[0], hi_out[0] = -1.0, -r
            lo_out[1], hi_out[1] = -r, r
            n = 2
        else:
            t1 = math.acos(r)
            t2 = math.pi - t1
            lo_out[0], hi_out[0] = t1, t2
            lo_out[1], hi_out[1] = t2, top
            n = 2
    else:
        lo_out[0] = -1.0 if dim == 3 else 0.0
        hi_out[0] = top
        n = 1
    return n


@njit
def weak_kernel_values(c1, c2, k, dim, tests, tb, tx, theta, gl_x, gl_w, out):
    r"""K_psi(c1, c2) = E[Theta(u) u (psi(s1') + psi(s2') - psi(c1) - psi(c2))] for a family of tests.

    The expectation is over the directions of c1, c2 and e.
    d = 3: the cosines mu_i = c_i.e / c_i are independent and uniform on [-1, 1]; the region
    a2 > a1 is integrated as mu1 outside, mu2 in (max(-1, c1 mu1/c2), 1] inside, the outer
    variable split at mu1 = +-c2/c1 where the inner range changes form.
    d = 2: phi, the angle between c1 and c2, and omega, the angle of e from g = c2 - c1
    (|omega| < pi/2 for an approaching pair), with u = |g| cos(omega) and
        u a1 = cos^2(omega) (c1 c2 cos(phi) - c1^2) + cos(omega) sin(omega) c1 c2 sin(phi),
        u a2 = cos^2(omega) (c2^2 - c1 c2 cos(phi)) + cos(omega) sin(omega) c1 c2 sin(phi),
    K = 1/(2 pi^2) Int_0^pi dphi |g| Int_{-pi/2}^{pi/2} domega cos(omega) [...]: the integrand is
    analytic except for |g| = sqrt(c1^2 + c2^2 - 2 c1 c2 cos(phi)), whose complex zeros lie at
    distance ~ |c1 - c2| / sqrt(c1 c2) from phi = 0; the phi panels are graded geometrically there.
    Test functions: ``tests`` = 0 gives psi = c^p for p in ``tx``; ``tests`` = 1 gives
    psi_i(c) = exp(theta W_tb(c)) T_i(min(2 c^2 / tx[0] - 1, 1)), i = 0..out.shape[1]-1
    (held at T_i(1) = 1 beyond c^2 = tx[0]).
    ``k``: the normal restitution factor.  ``out`` has shape (len(c1), number of tests).
    """
    nq = gl_x.size
    nt = out.shape[1]
    lo_out = np.empty(2)
    hi_out = np.empty(2)
    vals = np.empty(nt)
    base = np.empty(nt)
    tmp = np.empty(nt)
    edges = np.empty(64)
    for i in range(c1.size):
        a = c1[i]
        bb = c2[i]
        for j in range(nt):
            out[i, j] = 0.0
        _psi(a, tests, tb, tx, theta, nt, vals)
        _psi(bb, tests, tb, tx, theta, nt, tmp)
        for j in range(nt):
            base[j] = vals[j] + tmp[j]
        if dim == 3:
            npieces = _angle_pieces(a, bb, dim, lo_out, hi_out)
            for piece in range(npieces):
                lo = lo_out[piece]
                hi = hi_out[piece]
                half = 0.5 * (hi - lo)
                mid = 0.5 * (hi + lo)
                for q in range(nq):
                    v1 = mid + half * gl_x[q]
                    w1 = half * gl_w[q] * 0.5
                    a1 = a * v1
                    z = a1 / bb
                    if z >= 1.0:
                        continue
                    ilo = max(-1.0, z)
                    ihalf = 0.5 * (1.0 - ilo)
                    imid = 0.5 * (1.0 + ilo)
                    for r in range(nq):
                        a2 = bb * (imid + ihalf * gl_x[r])
                        u = a2 - a1
                        if u <= 0.0:
                            continue
                        s1 = math.sqrt(max(a * a + 2 * k * u * a1 + k * k * u * u, 0.0))
                        s2 = math.sqrt(max(bb * bb - 2 * k * u * a2 + k * k * u * u, 0.0))
                        _psi(s1, tests, tb, tx, theta, nt, vals)
                        _psi(s2, tests, tb, tx, theta, nt, tmp)
                        wgt = w1 * ihalf * gl_w[r] * 0.5 * u
                        for j in range(nt):
                            out[i, j] += wgt * (vals[j] + tmp[j] - base[j])
        else:
            r0 = abs(a - bb) / math.sqrt(a * bb)
            ne = 0
            edges[ne] = 0.0
            ne += 1
            step = 0.5 * r0
            while step < 0.5 and ne < 60:
                if step > 1e-7:
                    edges[ne] = step
                    ne += 1
                step *= 3.0
            for extra in (0.5, 1.2, 2.2):
                if extra > edges[ne - 1]:
                    edges[ne] = extra
                    ne += 1
            edges[ne] = math.pi
            ne += 1
            for p in range(ne - 1):
                half = 0.5 * (edges[p + 1] - edges[p])
                mid = 0.5 * (edges[p + 1] + edges[p])
                for q in range(nq):
                    phi = mid + half * gl_x[q]
                    cp = math.cos(phi)
                    sp = math.sin(phi)
                    g = math.sqrt(max(a * a + bb * bb - 2 * a * bb * cp, 0.0))
                    w1 = half * gl_w[q] * g / (2.0 * math.pi * math.pi)
                    for r in range(nq):
                        om = 0.25 * math.pi * (1.0 + gl_x[r])  # omega in (0, pi/2); +-omega below
                        co = math.cos(om)
                        so = math.sin(om)
                        w2 = 0.25 * math.pi * gl_w[r] * co
                        for sign in (-1.0, 1.0):
                            ua1 = co * co * (a * bb * cp - a * a) + sign * co * so * a * bb * sp
                            ua2 = co * co * (bb * bb - a * bb * cp) + sign * co * so * a * bb * sp
                            uu = g * g * co * co
                            s1 = math.sqrt(max(a * a + 2 * k * ua1 + k * k * uu, 0.0))
                            s2 = math.sqrt(max(bb * bb - 2 * k * ua2 + k * k * uu, 0.0))
                            _psi(s1, tests, tb, tx, theta, nt, vals)
                            _psi(s2, tests, tb, tx, theta, nt, tmp)
                            for j in range(nt):
                                out[i, j] += w1 * w2 * (vals[j] + tmp[j] - base[j])


@njit
def _even_powers(x, powers, out):
    """out[j] = x^(powers[j]/2) for ascending even powers, by repeated multiplication."""
    cur = 1.0
    m = 0
    for j in range(powers.size):
        while m < 0.5 * powers[j]:
            cur *= x
            m += 1
        out[j] = cur


@njit
def _psi(c, tests, tb, tx, theta, nt, out):
    if tests == 0:
        _even_powers(c * c, tx, out)
        return
    y = min(2.0 * c * c / tx[0] - 1.0, 1.0)  # held constant beyond c^2 = tx[0]
    scale = math.exp(theta * weight(c, tb))
    t0 = 1.0
    t1 = y
    out[0] = scale
    if nt > 1:
        out[1] = scale * y
    for j in range(2, nt):
        t2 = 2.0 * y * t1 - t0
        out[j] = scale * t2
        t0 = t1
        t1 = t2


@njit
def _barycentric_terms(nodes, bw, yi, terms):
    """terms_j = bw_j / (yi - nodes_j); returns the index of a node equal to yi, else -1."""
    for j in range(nodes.size):
        diff = yi - nodes[j]
        if diff == 0.0:
            return j
        terms[j] = bw[j] / diff
    return -1


@njit
def barycentric_matrix(nodes, bw, y, out):
    """Barycentric interpolation rows: out[i, j] with h(y_i) = sum_j out[i, j] h(nodes_j).

    ``bw``: the barycentric weights of ``nodes`` (second form, Berrut-Trefethen); a point
    that coincides with a node gets the unit row.  ``out`` has shape (len(y), len(nodes)).
    """
    terms = np.empty(nodes.size)
    for i in range(y.size):
        hit = _barycentric_terms(nodes, bw, y[i], terms)
        if hit >= 0:
            out[i, :] = 0.0
            out[i, hit] = 1.0
        else:
            out[i, :] = terms / terms.sum()


@njit
def barycentric_values(nodes, bw, values, y, out):
    """The barycentric interpolant of ``values`` (given at ``nodes``) at the points ``y``, into ``out``."""
    terms = np.empty(nodes.size)
    for i in range(y.size):
        hit = _barycentric_terms(nodes, bw, y[i], terms)
        out[i] = values[hit] if hit >= 0 else np.dot(terms, values) / terms.sum()


#: geometric ratio and end of the graded t-panels at the grazing end t = 0 of a speed-dependent
#: restitution (see :func:`gain_points_speed_dependent`)
GRAZING_RATIO = 4.0
GRAZING_START = 0.01


@njit
def _pade_restitution(v, pade):
    """(eps, v deps/dv) of eps(v) = (1 + p1 v)/(1 + p1 v + q2 v^2 + q3 v^3 + q4 v^4), pade = (p1, q2, q3, q4)."""
    p1, q2, q3, q4 = pade[0], pade[1], pade[2], pade[3]
    num = 1.0 + p1 * v
    den = num + v * v * (q2 + v * (q3 + v * q4))
    dden = p1 + v * (2.0 * q2 + v * (3.0 * q3 + v * 4.0 * q4))
    return num / den, v * (p1 * den - num * dden) / (den * den)


@njit
def _approach_speed(t, scale, pade):
    """(u, u / T'(u)) with T(u) = u (1 + eps(u))/2 = t, eps = Pade(v*), v* = scale u^(1/10), by Newton.

    T is strictly increasing (T' = (1 + eps + v* eps_v/10)/2 > 0 for the Pade form), and
    u lies in [t, 2t]; from u = t Newton converges in a few steps.
    """
    u = t
    for _ in range(60):
        eps, veps = _pade_restitution(scale * u**0.1, pade)
        slope = 0.5 * (1.0 + eps + 0.1 * veps)
        step = (0.5 * u * (1.0 + eps) - t) / slope
        u -= step
        if abs(step) <= 1e-15 * u:
            break
    eps, veps = _pade_restitution(scale * u**0.1, pade)
    return u, u / (0.5 * (1.0 + eps + 0.1 * veps))


@njit
def _transfer_limit(room, scale, pade):
    """The largest t = T(u) with U(t) - t = u (1 - eps(u))/2 <= ``room`` (a2 stays below L); inf if elastic.

    u (1 - eps(u))/2 increases strictly with u, so bisection on u brackets the root.
    """
    if scale == 0.0:
        return math.inf
    hi = 1.0
    while 0.5 * hi * (1.0 - _pade_restitution(scale * hi**0.1, pade)[0]) < room and hi < 1e300:
        hi *= 2.0
    lo = 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * mid * (1.0 - _pade_restitution(scale * mid**0.1, pade)[0]) < room:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-14 * hi:
            break
    return 0.5 * lo * (1.0 + _pade_restitution(scale * lo**0.1, pade)[0])


@njit
def gain_points_speed_dependent(s, scale, pade, dim, length, b, ang_x, ang_w, gl_x, gl_w, offsets, prune,
                                c1sq, a2sq, wts):
    r"""Quadrature points of exp(W(s)) Q+(s) for a restitution that depends on the normal impact speed.

    As :func:`gain_points`, with eps = eps(v*) the Pade form ``pade`` = (p1, q2, q3, q4),
    v* = ``scale`` u^(1/10) (u = a2 - a1 the normal approach speed; scale = 0: elastic).  A
    collision moves particle 1's normal component by T(u) = u (1 + eps(u))/2, so with t = T(u)
    (and u = U(t) its inverse)

        q(a', rho) = Int_0^inf dt  U(t)/T'(U(t)) f(sqrt((a'-t)^2 + rho^2)) g(a' - t + U(t)),

    which is the constant-eps integrand for U = t/k.  U(t) is analytic in t^(1/10) only, so the
    first t-panel [0, e1] is graded geometrically towards t = 0 (ratio GRAZING_RATIO) down to a
    panel [0, t0], t0 <= GRAZING_START, on which t = t0 w^10 makes the integrand analytic in w.
    Returns the number of points; the buffers need room for
    len(ang_x) * (len(offsets) + 16) * len(gl_x) points.  t is cut where a2 reaches ``length``.
    """
    ws = weight(s, b)
    count = 0
    edges = np.empty(offsets.size + 16)
    for ia in range(ang_x.size):
        ap, rho2 = _normal_frame(s, ang_x[ia], dim)
        room = length * length - rho2
        tmax = min(ap + math.sqrt(room), _transfer_limit(length - ap, scale, pade)) if room > 0.0 else 0.0
        if tmax <= 0.0:
            continue
        ne = _grazing_edges(max(ap, 0.0), tmax, offsets, edges)
        for p in range(ne - 1):
            for q in range(gl_x.size):
                t, dt = _panel_point(edges[p], edges[p + 1], p == 0, gl_x[q], gl_w[q])
                u, jac = _approach_speed(t, scale, pade)
                x1, a2, scaled = _scaled_pair(ws, ap, rho2, t, u, length, b, prune)
                if scaled > 0.0:
                    c1sq[count], a2sq[count] = x1, a2 * a2
                    wts[count] = ang_w[ia] * dt * jac * scaled
                    count += 1
    return count


@njit
def _normal_frame(s, angle, dim):
    """(a', rho^2): the normal component and squared perpendicular part of a speed s at the angle
    variable (mu = cos in d = 3, the angle theta in d = 2)."""
    if dim == 3:
        return s * angle, s * s * (1.0 - angle * angle)
    return s * math.cos(angle), (s * math.sin(angle)) ** 2


@njit
def _grazing_edges(base, tmax, offsets, edges):
    """t-panel edges on [0, tmax]: base + offsets inside, and below the first of them a geometric
    grading (ratio GRAZING_RATIO) down to a first panel no longer than GRAZING_START; returns their number."""
    inner = [base + o for o in offsets if 1e-12 < base + o < tmax - 1e-12]
    first = inner[0] if len(inner) > 0 else tmax
    levels = 0
    while first / GRAZING_RATIO**levels > GRAZING_START and levels < 13:
        levels += 1
    edges[0] = 0.0
    for j in range(levels):
        edges[1 + j] = first / GRAZING_RATIO ** (levels - j)
    ne = levels + 1
    for e in inner + [tmax]:
        if ne == levels + 1 or e > edges[ne - 1] + 1e-12:
            edges[ne] = e
            ne += 1
    return ne


@njit
def _panel_point(lo, hi, grazing, x, w):
    """(t, weight) of the Gauss-Legendre point (x, w) of [-1, 1] on the panel [lo, hi]; on the
    grazing panel (lo = 0) through t = hi z^10, z = (1 + x)/2, which makes t^(1/10) analytic."""
    if grazing:
        z = 0.5 * (1.0 + x)
        return hi * z**10, 5.0 * hi * z**9 * w
    return 0.5 * (hi + lo) + 0.5 * (hi - lo) * x, 0.5 * (hi - lo) * w


@njit
def _scaled_pair(ws, ap, rho2, t, u, length, b, prune):
    """(c1^2, a2, exp(W(s) - W(c1) - W(a2))) of the pre-collision pair at (t, u); the last is 0 where the
    pair lies beyond ``length`` or below exp(-prune)."""
    x1 = (ap - t) ** 2 + rho2
    a2 = ap - t + u
    if x1 >= length * length or abs(a2) >= length:
        return x1, a2, 0.0
    expo = ws - weight(math.sqrt(x1), b) - weight(abs(a2), b)
    return x1, a2, math.exp(expo) if expo >= -prune else 0.0
