"""Everything sonine derives on paper: no randomness, no I/O."""

from sonine.theory.collision import (
    collision_matrices,
    collision_matrix,
    collision_prefactor,
    collisional_moment,
    collisional_moment_jacobian,
)
from sonine.theory.hierarchy import (
    HierarchySolution,
    hierarchy_residual,
    solve_hierarchies,
    solve_hierarchy,
    solve_linearised,
)
from sonine.theory.polynomials import (
    coefficients_from_moments,
    maxwell_moment,
    moments_from_coefficients,
    sonine_polynomial,
    sonine_polynomial_coefficients,
)
from sonine.theory.predictions import (
    TABLE_KEYS,
    a2_a3_closed_form,
    a2_a3_linear,
    a2_a3_nonlinear,
    a2_nonlinear,
    a2_van_noije_ernst,
    cooling_rate,
    nonlinear_a2_cubic,
    tail_exponent,
    tail_exponent_bp06,
    theory_table,
)

__all__ = [
    "coefficients_from_moments",
    "maxwell_moment",
    "moments_from_coefficients",
    "sonine_polynomial",
    "sonine_polynomial_coefficients",
    "collision_matrices",
    "collision_matrix",
    "collision_prefactor",
    "collisional_moment",
    "collisional_moment_jacobian",
    "HierarchySolution",
    "hierarchy_residual",
    "solve_hierarchies",
    "solve_hierarchy",
    "solve_linearised",
    "TABLE_KEYS",
    "a2_a3_closed_form",
    "a2_a3_linear",
    "a2_a3_nonlinear",
    "a2_nonlinear",
    "a2_van_noije_ernst",
    "cooling_rate",
    "nonlinear_a2_cubic",
    "tail_exponent",
    "tail_exponent_bp06",
    "theory_table",
]
