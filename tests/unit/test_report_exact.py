"""The exact HCS in the report: the figures carry the exact curve and the summary's
sections against it are computed from the data (reduced resolution: 32 nodes, no refinement)."""

import math

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.report import ReportResult, claims, compute, exact, figures, key_numbers, render
from sonine.report import style as st
from sonine.theory import Resolution, solve_hcs
from sonine.theory import predictions as th

EPS = (0.99, 0.95, 0.9, 0.5)
N = 10_000
OFFSET = {2: 5e-4, 3: -1e-4, 4: 0.0, 5: 0.0, 6: 0.0}  # what the synthetic DSMC rows add to the exact a_p
SIGMA = 1e-4


@pytest.fixture(scope="module")
def solutions():
    # 32 nodes near eps = 1 (a2 to ~3e-9 there); 24 nodes and one continuation step far from it
    near = solve_hcs([0.99, 0.95], 3, resolution=Resolution(nodes=32, radial=8, angular=8), refine=False)
    far = solve_hcs([0.9, 0.5], 3, resolution=Resolution(nodes=24, radial=6, angular=6), refine=False, max_step=0.5)
    return {s.eps: s for s in near + far}


@pytest.fixture(scope="module")
def rows(solutions):
    out = []
    for e, s in sorted(solutions.items()):
        row = {"eps": e, "dim": 3, "particles": N, "replicas": 4, "collisions_per_particle": 100}
        for p in range(2, 7):
            row[f"a{p}"] = s.a(p) + OFFSET[p]
            row[f"a{p}_err"] = SIGMA
        row["a6_reliable"] = e != 0.9  # one unreliable a6: a cross, no band, no z
        out.append(row)
    return out


class _Report:
    """The summary's numbers and text against the exact solution, as build_report computes them
    (without drawing: the figures' files are tested through `sonine report`, test_report_cli)."""

    def __init__(self, rows, solutions):
        curves = exact.exact_curves(solutions)
        theory = compute.theory_curves(curves["eps"], 3)
        self.hierarchy = hierarchy = compute.hierarchy_solutions(curves["eps"], 3, 10)
        self.numbers = claims.summary_numbers(rows, theory, hierarchy, [])
        self.numbers["exact"] = exact.exact_numbers(rows, theory, hierarchy, curves, solutions, 3, "test grid")
        self.text = render.render_summary(rows, self.numbers, [], [])
        self.key = key_numbers(ReportResult(numbers=self.numbers))


@pytest.fixture(scope="module")
def report(rows, solutions):
    return _Report(rows, solutions)


def test_summary_has_the_exact_sections(report):
    for heading in ("## The exact cooling state", "### Which theory describes the cooling state",
                    "### Does the truncated hierarchy converge", "### DSMC against the exact solution",
                    "### The exact tail against (eq:tail)"):
        assert heading in report.text
    assert "not measured here: the table holds runs at a single N (10000)" in report.text
    assert "| 0.50 | 0.0" in report.text  # the exact a2 at a highlighted eps is tabulated
    headline = report.key["exact"]
    assert headline["n_eps"] == len(EPS) and headline["hierarchy_agrees_for_eps_ge"] == 0.95


def test_hierarchy_meets_the_exact_solution_near_eps_1(report, solutions):
    x = report.numbers["exact"]
    assert x["hierarchy"]["runs"]["agrees"] == [(0.95, 0.99)]
    near = {e: solutions[e] for e in (0.99, 0.95)}
    h = exact.hierarchy_versus_exact(exact.exact_curves(near), compute.hierarchy_solutions([0.99, 0.95], 3, 10))
    assert h["eps"].tolist() == [0.95, 0.99]
    assert np.all(h["distance"][:, h["orders"].index(10)] < 1e-6)
    assert np.all(h["distance"][:, h["orders"].index(3)] > 1e-6)  # the low orders are not there yet


def test_theory_ranges_are_measured_on_the_exact_grid(report, solutions):
    grid = np.array(sorted(solutions))
    exact_a2 = np.array([solutions[e].a(2) for e in grid])
    vne = th.a2_van_noije_ernst(grid, 3)
    entry = next(t for t in report.numbers["exact"]["theories"] if t["key"] == "a2_vne")
    close = np.abs(vne - exact_a2) <= 1e-3
    low = None
    for e, ok in zip(grid[::-1], close[::-1]):
        if not ok:
            break
        low = e
    assert entry["abs_from"] == low
    assert math.isclose(entry["max_abs"], float(np.max(np.abs(vne - exact_a2))), rel_tol=1e-12)
    assert any(t["key"] == "hierarchy_10" and t["coefficient"] == "a3" for t in report.numbers["exact"]["theories"])


def test_dsmc_offset_is_the_difference_to_the_exact_values(report):
    offs = {o["p"]: o for o in report.numbers["exact"]["offsets"]}
    assert math.isclose(offs[2]["mean"], OFFSET[2], rel_tol=1e-9)
    assert math.isclose(offs[2]["n_times_mean"], OFFSET[2] * N, rel_tol=1e-9)
    assert offs[2]["n_within"] == 0 and math.isclose(offs[2]["chi2_mean"], 0.0, abs_tol=1e-12)
    assert offs[3]["n_within"] == len(EPS)  # 1 sigma off: within 3 sigma everywhere
    assert offs[6]["n"] == len(EPS) - 1  # the unreliable a6 makes no z


def test_exact_tail_and_the_power_hypothesis_come_from_the_solution(report, solutions):
    tail = report.numbers["exact"]["tail"]
    assert [t["eps"] for t in tail] == [0.5]  # the only eps whose domain reaches the tail
    t, sol = tail[0], solutions[0.5]
    assert t["b_eq"] == pytest.approx(float(th.tail_exponent(0.5, 3, mu2=sol.mu2)), rel=1e-14)
    assert t["delta_spec"] == pytest.approx(3 - 8 / (1.5 * 2.5), rel=1e-14)
    c = np.linspace(*sol.tail_window, 41)
    slope = np.polyfit(np.log(c), np.log(sol(c)) + t["b_eq"] * c, 1)[0]
    assert t["power_delta"] == pytest.approx(-slope, rel=1e-10)
    v = report.numbers["exact"]["delta_verdict"]
    assert v["supports"] == (abs(t["power_delta"] - t["delta_spec"]) <= exact.DELTA_TOL
                             and abs(t["power_delta_low"] - t["power_delta_high"]) <= exact.DELTA_TOL)


def test_figures_carry_the_exact_curve(rows, solutions, report):
    curves = exact.exact_curves(solutions)
    theory = compute.theory_curves(curves["eps"], 3)
    ax = figures.plot_a2(rows, theory, exact=curves).axes[0]
    line = next(ln for ln in ax.get_lines() if ln.get_label() == st.EXACT_LABEL)
    assert np.array_equal(line.get_xdata(), curves["eps"]) and np.array_equal(line.get_ydata(), curves["a2"])
    ax = figures.plot_a456(rows, exact=curves).axes[0]
    assert {ln.get_label() for ln in ax.get_lines()} >= {"exact $a_4$", "exact $a_5$", "exact $a_6$"}
    fig = figures.plot_hierarchy(rows, report.hierarchy, exact=curves)
    assert "exact" in fig.axes[5].get_ylabel()
    assert any(np.array_equal(ln.get_ydata(), curves["a4"]) for ln in fig.axes[2].get_lines())
    fig = figures.plot_offset(rows, curves)
    points = next(ln for ln in fig.axes[0].get_lines() if "DSMC" in ln.get_label())
    assert np.allclose(points.get_ydata(), OFFSET[2], rtol=0, atol=1e-15)
    # Fig. 5: the exact f/phi over the DSMC histogram of eps = 0.5
    sol = solutions[0.5]
    edges = np.linspace(0.0, 6.0, 121)
    shell = 4 * np.pi * 0.5 * (edges[1:] + edges[:-1]) ** 2 * np.diff(edges)
    counts = np.round(1e6 * sol(0.5 * (edges[1:] + edges[:-1])) * shell)[None, :].repeat(2, axis=0)
    _, analyses = compute.tail_table(rows, {0.5: (edges, counts)}, 3)
    ax = figures.plot_distribution(analyses, exact=solutions).axes[0]
    c = np.linspace(0.0, 2.0, 5)
    line = next(ln for ln in ax.get_lines() if ln.get_color() == st.EXACT_STYLE["color"])
    x, y = line.get_xdata(), line.get_ydata()
    assert np.allclose(np.interp(c, x, y), sol(c) / (np.pi ** -1.5 * np.exp(-c**2)), rtol=1e-3)


def test_exact_settings_grid_and_spline():
    assert exact.ExactSettings.from_environment(environ={"SONINE_EXACT": "off"}) is None
    plain = exact.ExactSettings.from_environment(0.01, environ={})
    assert plain.step == 0.01 and plain.resolution is None and plain.tolerance is None
    s = exact.ExactSettings.from_environment(environ={"SONINE_EXACT": "step=0.1, nodes=20, tolerance=1e-3"})
    assert (s.step, s.resolution, s.tolerance) == (0.1, Resolution(nodes=20), 1e-3)
    with pytest.raises(ParameterError, match="SONINE_EXACT"):
        exact.ExactSettings.from_environment(environ={"SONINE_EXACT": "nodez=3"})
    grid = exact.exact_grid([{"eps": 0.12}, {"eps": 0.5}], 0.05)
    assert grid[0] == pytest.approx(0.1) and grid[-1] == 1.0 and grid.size == 19
    assert exact.exact_grid([{"eps": 0.6}], 0.25).tolist() == [0.5, 0.7, 0.75, 0.9, 1.0]
    curves = {"eps": np.linspace(0.5, 1.0, 11), "a2": np.sin(np.linspace(0.5, 1.0, 11))}
    assert exact.exact_at(curves, [0.55, 0.73, 0.3], "a2")[:2] == pytest.approx(np.sin([0.55, 0.73]), abs=1e-6)
    assert np.isnan(exact.exact_at(curves, [0.3], "a2")[0])
    assert 0 < exact.exact_interpolation_error(curves, "a2") < 1e-5
