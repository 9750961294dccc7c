r"""The scaling terms of the steady scaled Boltzmann equation: what distinguishes the homogeneous states.

A steady scaled state solves (lambda A + B) h = exp(W) I[f, f], lambda = mu_2/d, with the
collision operator of :mod:`sonine.theory.boltzmann.operator` and the matrices A, B here, in
the representation f = exp(-W) h(c^2) at the nodes c_n.
"""

from __future__ import annotations

import math

import numpy as np

from sonine.theory.boltzmann.basis import c_weight_prime
from sonine.theory.boltzmann.operator import CollisionOperator
from sonine.theory.states import as_state

__all__ = ["hcs_scaling_term", "laplacian_term", "scaling_terms"]


def hcs_scaling_term(op: CollisionOperator) -> np.ndarray:
    r"""The HCS scaling term as a matrix S: exp(W) (d f + c f')(c_n) = (S h)_n.

    The cooling state's equation is lambda S h = exp(W) I[f, f] (eq:fviaI, lambda = mu_2/d); a
    driven state replaces this term (:func:`scaling_terms`) and keeps the collision operator.
    """
    c = op.basis.c
    return np.diag(op.dim - c_weight_prime(c, op.b)) + (2 * c * c)[:, None] * op.basis.derivative()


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
    r"""(A, B) of a state's scaled equation (lambda A + B) h = exp(W) I[f, f], lambda = mu_2/d.

    The steady scaled equation of the thermostat family
    (d f/dt = J[f, f] + gamma d_v.(v f) + (xi^2/2) nabla_v^2 f) is
    I[f, f] = -gamma* nabla.(c f) - (xi*^2/2) nabla^2 f with xi*^2 = gamma* + lambda
    (its moments are (S8), :func:`sonine.theory.states.moment_closure`).  With S of
    :func:`hcs_scaling_term` (exp(W) nabla.(c f)) and L of :func:`laplacian_term`:
    hcs (the Gaussian thermostat: gamma* = -lambda, xi = 0) A = S; white noise
    (gamma* = 0) A = -L/2; fokker-planck (gamma* = G) A = -L/2, B = -G (S + L/2).
    B is None where it vanishes, so that the cooling state's left-hand side is lambda (S h) alone.
    The collision operator is the same for every state.
    """
    st = as_state(state)
    if st.is_hcs:
        return hcs_scaling_term(op), None
    half_lap = 0.5 * laplacian_term(op)
    return -half_lap, (-st.gamma * (hcs_scaling_term(op) + half_lap) if st.gamma else None)
