"""The exact time-dependent cooling solve from a Maxwellian (sonine.theory.boltzmann.transient)."""

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.theory.boltzmann import Resolution, solve_hcs, solve_transient


def test_elastic_maxwellian_stays_maxwellian():
    out = solve_transient(1.0, 3, [0.0, 1.0, 5.0], step_check=False)
    for p in range(2, 7):
        assert np.max(np.abs(out[f"a{p}"])) < 1e-10
    assert np.max(np.abs(out["lnT"])) < 1e-12


def test_initial_cooling_slope_in_collision_count():
    eps, d, s = 0.5, 3, 1e-4
    out = solve_transient(eps, d, [s], step_check=False)
    slope = out["lnT"][0] / s
    assert slope == pytest.approx(-(1 - eps**2) / d, rel=1e-5)


def test_late_time_reaches_the_steady_state():
    out = solve_transient(0.5, 3, [40.0])
    steady = solve_hcs([0.5], 3, resolution=Resolution(), refine=False)[0]
    assert abs(out["a2"][0] - steady.a(2)) < 1e-8
    assert abs(out["a3"][0] - steady.a(3)) < 1e-8
    assert out["step_change"][0] < 1e-8
    assert out["kappa_max"] < 1e-6


def test_rejects_negative_times():
    with pytest.raises(ParameterError):
        solve_transient(0.5, 3, [-1.0])
