r"""Weighted least-squares fit of a straight line, the one line fit of the tail analyses.

Every tail exponent of the package is a straight line through transformed data: ln f~
against c (the cooling state's B e^(-bc)), against c^(3/2) or c^2 (the driven states), or
ln f~ + b c against ln c (the sub-leading power c^(-delta)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LineFit", "weighted_line"]


@dataclass(frozen=True)
class LineFit:
    """A straight line y = intercept + slope x fitted by :func:`weighted_line`.

    slope_err, intercept_err, covariance: from the weights as given (not rescaled by
    chi2 / dof); chi2 = sum_i w_i^2 r_i^2 with the residuals r_i = y_i - (intercept + slope x_i)
    (w_i = 1 without weights); dof = n - 2.
    """

    slope: float
    intercept: float
    slope_err: float
    intercept_err: float
    covariance: np.ndarray
    chi2: float
    dof: int
    residuals: np.ndarray


def weighted_line(x, y, w=None) -> LineFit:
    r"""The line y = beta_0 + beta_1 x that minimises chi^2 = sum_i w_i^2 (y_i - beta_0 - beta_1 x_i)^2.

    ``w``: weights multiplying the residuals, w_i = 1/sigma_i for standard errors sigma_i of y
    (None: all 1).  The solution is that of the normal equations,

        (X^T W^2 X) beta = X^T W^2 y,   X = [1, x],   cov(beta) = (X^T W^2 X)^{-1},

    computed as numpy.polyfit(x, y, 1, w=w) does (least squares on the weighted design
    matrix with its columns scaled to unit norm, which keeps it well conditioned), so that
    slope and intercept are those of numpy.polyfit to the last bit.  Valid for n >= 2
    points with at least two distinct x (the errors need n >= 2, chi2 / dof needs n >= 3).
    """
    x = np.asarray(x) + 0.0
    y = np.asarray(y) + 0.0
    if x.ndim != 1 or x.shape != y.shape or x.size < 2:
        raise ValueError(f"weighted_line needs 1-d x and y of the same length >= 2, got {x.shape} and {y.shape}")
    lhs = np.vander(x, 2)
    rhs = y.copy()
    if w is not None:
        w = np.asarray(w) + 0.0
        if w.shape != y.shape:
            raise ValueError(f"weights of shape {w.shape} for data of shape {y.shape}")
        lhs *= w[:, np.newaxis]
        rhs *= w
    scale = np.sqrt((lhs * lhs).sum(axis=0))
    lhs /= scale
    coef, _resids, rank, _sv = np.linalg.lstsq(lhs, rhs, x.size * np.finfo(x.dtype).eps)
    if rank != 2:
        raise ValueError("weighted_line: the x values do not determine a line (rank < 2)")
    coef = coef / scale
    cov = np.linalg.inv(lhs.T @ lhs) / np.outer(scale, scale)
    slope, intercept = float(coef[0]), float(coef[1])
    resid = y - (intercept + slope * x)
    weighted = resid if w is None else w * resid
    return LineFit(slope=slope, intercept=intercept, slope_err=float(np.sqrt(cov[0, 0])),
                   intercept_err=float(np.sqrt(cov[1, 1])), covariance=cov, chi2=float(np.sum(weighted**2)),
                   dof=int(x.size - 2), residuals=resid)
