"""Everything sonine derives on paper: no randomness, no I/O."""

from sonine.theory.polynomials import (
    coefficients_from_moments,
    maxwell_moment,
    moments_from_coefficients,
    sonine_polynomial,
    sonine_polynomial_coefficients,
)

__all__ = [
    "coefficients_from_moments",
    "maxwell_moment",
    "moments_from_coefficients",
    "sonine_polynomial",
    "sonine_polynomial_coefficients",
]
