"""The package's table of the exact HCS (sonine/data/exact_hcs.json): it loads, covers d = 2, 3 at
eps = 0.10 ... 1.00 by 0.01, re-solving entries at its settings reproduces them, and a report at
the solver's default resolution reads it instead of solving (solving only off its grid)."""

import numpy as np
import pytest

import sonine
from sonine._validate import parse_eps
from sonine.report import exact
from sonine.theory import solve_hcs
from sonine.theory.boltzmann import DEFAULT_TOLERANCE, Resolution
from sonine.theory.boltzmann.table import TABLE_DIMS, table_header, tabulated, tabulated_eps

GRID = parse_eps("0.1:1.0:0.01")
#: re-solved entries: cheap (few nodes, one continuation step from eps = 1), one per d, and one with a
#: tail fit that the table reached by 20 continuation steps and a fresh solve reaches in two
RESOLVED = ((3, 0.99), (2, 0.97), (3, 0.8))
AGREE = 1e-9
#: absolute floor of that agreement for the coefficients: Newton stops once its step is below 1e-13
#: (1e-11 after a few iterations) of max|h|, so the last digits of a tiny a_p (a9, a10 ~ 1e-7 .. 1e-6)
#: follow the BLAS kernels the CPU gets (an AVX-512 host re-solved a10 at eps = 0.99 to 2.7e-14 of
#: the table's, a9 at 0.8 to 1.4e-15).  A re-solve that moves any a_p by more than 1e-12 still fails.
AGREE_ABS = 1e-12


def test_header_records_version_and_settings():
    head = table_header()
    assert head["version"] == sonine.__version__
    assert head["eps"] == "0.1:1.0:0.01" and head["state"] == "hcs" and head["dims"] == [2, 3]
    assert head["tolerance"] == {str(d): DEFAULT_TOLERANCE[d] for d in TABLE_DIMS}
    assert "benchmarks/make_exact_table.py" in head["command"]


@pytest.mark.parametrize("dim", TABLE_DIMS)
def test_table_covers_the_grid_converged_at_the_default_settings(dim):
    np.testing.assert_array_equal(tabulated_eps(dim), GRID)
    for e in GRID:
        sol = tabulated(e, dim)
        assert sol.eps == e and sol.dim == dim and sol.state == "hcs"
        assert sol.resolution == Resolution.default(dim, e).refined()  # the solver returns the refined solve
        assert sol.with_tolerance(DEFAULT_TOLERANCE[dim]).converged
        assert set(sol.coefficients) == set(range(2, 11)) and np.isfinite(sol.mu2)
    assert tabulated(0.105, dim) is None and tabulated(0.05, dim) is None


def test_off_grid_and_other_dimensions_are_not_tabulated():
    assert tabulated(0.5, 4) is None and tabulated_eps(4).size == 0
    assert tabulated(0.5 + 1e-12, 3) is not None  # within the grid's 1e-9


@pytest.mark.parametrize(("dim", "eps"), RESOLVED)
def test_resolving_an_entry_reproduces_it(dim, eps):
    (fresh,) = solve_hcs(eps, dim)  # the table's settings: default resolution and tolerance
    table = tabulated(eps, dim)
    assert fresh.converged and fresh.resolution == table.resolution
    for p in range(2, 11):
        assert fresh.a(p) == pytest.approx(table.a(p), rel=AGREE, abs=AGREE_ABS), p
    for name in ("mu2", "lam"):
        assert getattr(fresh, name) == pytest.approx(getattr(table, name), rel=AGREE, abs=1e-15), name
    if table.tail_window is None:
        assert fresh.tail_window is None and fresh.tail_b is None
    else:
        for name in ("tail_b", "tail_prefactor"):
            assert getattr(fresh, name) == pytest.approx(getattr(table, name), rel=AGREE), name
        assert fresh.tail_window == pytest.approx(table.tail_window, rel=AGREE)
    assert fresh.refinement_change == pytest.approx(table.refinement_change, abs=AGREE)
    c = np.linspace(0.0, 0.9 * table.length, 60)
    np.testing.assert_allclose(fresh(c), table(c), rtol=AGREE, atol=0)


def test_a_tabulated_solution_evaluates_f_at_its_nodes():
    sol = tabulated(0.5, 3)
    np.testing.assert_allclose(sol(sol.c), sol.f, rtol=1e-12)
    assert sol.f.shape == sol.h.shape == (sol.resolution.nodes,)


def test_report_reads_the_table_on_its_grid_and_solves_off_it(monkeypatch):
    import sonine.cache

    asked = []

    def fake_solve(eps, dim, **kw):
        asked.append(list(eps))
        return [tabulated(0.5, dim).with_tolerance(1.0)] * len(eps)  # a stand-in: what was asked is the test

    monkeypatch.setattr(sonine.cache, "solve_cached", fake_solve)
    sols, notes = exact.exact_solutions([0.3, 0.5, 0.95, 1.0], 3, exact.ExactSettings())
    assert asked == [] and notes == [] and sorted(sols) == [0.3, 0.5, 0.95, 1.0]
    assert sols[0.3].a(2) == tabulated(0.3, 3).a(2)
    exact.exact_solutions([0.305, 0.5], 3, exact.ExactSettings())
    assert asked == [[0.305]]
    exact.exact_solutions([0.5], 3, exact.ExactSettings(resolution=Resolution(nodes=16)))
    exact.exact_solutions([0.5], 3, exact.ExactSettings(table=False))
    exact.exact_solutions([0.5], 3, exact.ExactSettings(), state="white-noise")
    assert asked == [[0.305], [0.5], [0.5], [0.5]]


def test_table_solutions_are_judged_against_the_settings_tolerance():
    sols, notes = exact.exact_solutions([0.5], 3, exact.ExactSettings(tolerance=1e-30))
    assert sols == {} and len(notes) == 1 and "refinement change" in notes[0]


def test_environment_turns_the_table_off():
    env = exact.ExactSettings.from_environment(environ={"SONINE_EXACT": "table=off"})
    assert not env.table and not env.uses_table
    assert exact.ExactSettings.from_environment(environ={}).uses_table
    assert not exact.ExactSettings.from_environment(environ={"SONINE_EXACT": "nodes=20"}).uses_table
    assert "package's table" in exact.ExactSettings().describe()
