"""The exact transient solve of viscoelastic particles (sonine.theory.boltzmann.viscoelastic)."""

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.theory.boltzmann import Resolution
from sonine.theory.boltzmann.solution import maxwellian_start
from sonine.theory.boltzmann.viscoelastic import (
    ViscoelasticOperator,
    solve_transient_viscoelastic,
    viscoelastic_operator_slopes,
)
from sonine.theory.viscoelastic import evolve_viscoelastic, viscoelastic_initial_slopes

SMALL = {3: Resolution(nodes=40, radial=10, angular=8, weight_cut=60.0),
         2: Resolution(nodes=48, radial=10, angular=8, weight_cut=60.0)}


@pytest.mark.parametrize("dim", [3, 2])
def test_maxwellian_slopes_match_the_exact_pair_moments(dim):
    # the gain with eps(g_n) against the independent 1-d pair integrals of a Maxwellian
    delta = 0.3
    op = ViscoelasticOperator(dim, SMALL[dim], (delta, delta))
    got = viscoelastic_operator_slopes(op, maxwellian_start(op), delta)
    exact = viscoelastic_initial_slopes(delta, dim)
    assert got["a2"] == pytest.approx(float(exact["a2"]), abs=2e-8)
    assert got["lnT"] == pytest.approx(-float(exact["cooling_rate"]), abs=2e-8)


def test_zero_dissipation_is_elastic():
    out = solve_transient_viscoelastic(0.0, 3, [0.0, 1.0, 3.0], resolution=SMALL[3], step_check=False)
    for p in range(2, 7):
        assert np.max(np.abs(out[f"a{p}"])) < 1e-10
    assert np.max(np.abs(out["lnT"])) < 1e-12
    assert out["t"] == pytest.approx([0.0, 1.0, 3.0], abs=1e-8)


def test_interpolated_operator_holds_at_its_nodes():
    op = ViscoelasticOperator(3, SMALL[3], (0.08, 0.1), nodes=3)
    for k, delta in enumerate(op.deltas):
        op.set_dissipation(delta)
        np.testing.assert_allclose(op.gain, op.gains[k], rtol=1e-12, atol=1e-14)


def test_transient_follows_the_first_sonine_theory_loosely():
    times = [0.5, 2.0, 5.0]
    out = solve_transient_viscoelastic(0.1, 3, times, resolution=SMALL[3], delta_nodes=3, step_check=False)
    sonine = evolve_viscoelastic(0.1, 3, times)
    # the exact a2 departs from the linear first-Sonine a2 by a few % (6 % at s = 5)
    assert np.all(np.abs(out["a2"] / sonine["a2"] - 1) < 0.1)
    assert out["lnT"] == pytest.approx(sonine["lnT"], abs=1e-3)
    assert out["delta"] == pytest.approx(0.1 * np.exp(0.1 * out["lnT"]))
    slopes = viscoelastic_initial_slopes(0.1, 3)
    assert out["initial_slopes"]["a2"] == pytest.approx(float(slopes["a2"]), abs=1e-7)


def test_rejects_bad_input():
    with pytest.raises(ParameterError):
        solve_transient_viscoelastic(0.1, 3, [-1.0])
    with pytest.raises(ParameterError):
        solve_transient_viscoelastic(0.1, 3, [1.0], initial="shell")
    with pytest.raises(ParameterError):
        solve_transient_viscoelastic(1.5, 3, [1.0])
