"""Each figure function draws on the Axes it is given, returns its Figure, takes a DataFrame too,
and skips what the data lack."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from sonine.analysis.distribution import histogram_moments, maxwell_bin_probabilities
from sonine.analysis.synthetic import crossover_bin_probabilities, multinomial_histogram
from sonine.report import compute, figures
from sonine.theory.polynomials import coefficients_from_moments
from sonine.theory.predictions import tail_exponent

EPS = (0.1, 0.3, 0.5, 0.9, 1.0)  # 0.7 left out on purpose
EDGES = np.arange(401) * 0.025


@pytest.fixture(scope="module")
def data():
    """HCS-like synthetic sweep: crossover distributions with b(eps) of (eq:tail), 4 replicas each."""
    rows, hists = [], {}
    for e in EPS:
        b = float(tail_exponent(e, 3))
        p = crossover_bin_probabilities(EDGES, b, 3) if b < 60 else maxwell_bin_probabilities(EDGES, 3)
        counts = multinomial_histogram(p, 6_000_000, seed=int(round(100 * e)), replicas=4)
        a = np.array([coefficients_from_moments(histogram_moments(EDGES, c, kmax=6), 3)[2:] for c in counts])
        row = {"eps": e, "dim": 3, "particles": 1000, "collisions_per_particle": 100.0, "replicas": 4}
        for k in range(2, 7):
            row[f"a{k}"] = float(a[:, k - 2].mean())
            row[f"a{k}_err"] = float(a[:, k - 2].std(ddof=1) / 2)
        rows.append(row)
        hists[e] = (EDGES, counts)
    grid = compute.theory_grid(rows)
    theory = compute.theory_curves(grid, 3)
    tails, analyses = compute.tail_table(rows, hists, 3, theory=theory)
    return rows, theory, tails, analyses


def _axes(n=1):
    fig = Figure()
    return fig.subplots(1, n) if n > 1 else fig.add_subplot()


def test_coefficient_figures_draw_on_the_given_axes(data):
    rows, theory, _, _ = data
    ax = _axes()
    assert figures.plot_a2(rows, theory, ax=ax) is ax.figure
    labels = [line.get_label() for line in ax.get_lines()]
    assert sum("a_2" in lab or "a_2$" in lab for lab in labels) >= 4  # vNE, non-linear, a2-a3 linear/non-linear
    assert len(ax.containers) == 1 and len(ax.containers[0].lines[0].get_xdata()) == len(rows)
    ax = _axes()
    figures.plot_a3(rows, theory, ax=ax)
    assert len(ax.containers) == 1
    ax = _axes()
    figures.plot_a456(rows, ax=ax)
    assert [c.get_label() for c in ax.containers] == ["$a_4$", "$a_5$", "$a_6$"]


def test_breakdown_skips_missing_eps(data):
    rows = data[0]
    fig = figures.plot_breakdown(rows)  # ax=None: a new Figure, no pyplot
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == [r"$\varepsilon = 0.9$", r"$\varepsilon = 0.5$", r"$\varepsilon = 0.3$", r"$\varepsilon = 0.1$"]
    assert ax.get_yscale() == "log"


def test_tail_rules_on_the_synthetic_sweep(data):
    _, _, tails, analyses = data
    by_eps = {t["eps"]: t for t in tails}
    assert np.isfinite(by_eps[0.1]["b"]) and by_eps[0.1]["reason"] == "ok"
    assert not np.isfinite(by_eps[1.0]["c_star"]) and not np.isfinite(by_eps[1.0]["b"])
    # the exponent fitted in the window is a local slope of the crossover family: below b(eps)
    assert by_eps[0.1]["b"] < by_eps[0.1]["b_maxwell"]
    assert set(analyses) == set(EPS)


def test_distribution_and_tail_figures(data):
    _, theory, tails, analyses = data
    fig = figures.plot_distribution(analyses)
    grid = np.array(fig.axes).reshape(2, 3)
    titles = [ax.get_title() for ax in grid.ravel()[:4]]
    assert titles[0].startswith(r"$\varepsilon = 0.9$") and "no tail fit" in titles[0]
    assert titles[3].startswith(r"$\varepsilon = 0.1$") and "b =" in titles[3]
    assert not grid.ravel()[4].axison  # 0.7 is missing: its panel is blank
    ax_b, ax_c = figures.plot_tail(tails, theory).axes
    resolved = sum(np.isfinite(t["b"]) for t in tails)
    assert len(ax_b.containers[0].lines[0].get_xdata()) == resolved
    assert ax_b.get_yscale() == "log"


def test_hierarchy_figure(data):
    rows, _, _, _ = data
    sols = compute.hierarchy_solutions(compute.theory_grid(rows, step=0.02), 3, 10)
    axes = Figure().subplots(2, 3)
    assert figures.plot_hierarchy(rows, sols, axes=axes) is axes[0, 0].figure
    out = axes
    # a2 panel: one line per order 3..10 plus the DSMC points
    assert len([line for line in out[0, 0].get_lines() if line.get_label().startswith("$k_0")]) == 8
    # a6 panel: only the orders k0 >= 6 carry a6
    assert len([line for line in out[1, 1].get_lines() if line.get_label().startswith("$k_0")]) == 5
    assert out[1, 2].get_xlabel().startswith("truncation order")


def test_no_pyplot_figures_are_left_open(data):
    import matplotlib.pyplot as plt

    figures.plot_a2(data[0], data[1])
    assert plt.get_fignums() == []


def test_figures_take_the_dataframe_of_sonine_load(data):
    """A DataFrame gives the same drawing as the rows it was made from; theory=None computes the curves."""
    import pandas as pd

    rows, theory, _, _ = data
    from_rows = figures.plot_a2(rows, theory).axes[0]
    from_frame = figures.plot_a2(pd.DataFrame(rows)).axes[0]
    assert [line.get_label() for line in from_frame.get_lines()] == [line.get_label() for line in from_rows.get_lines()]
    for a, b in zip(from_frame.get_lines(), from_rows.get_lines()):
        np.testing.assert_array_equal(a.get_ydata(), b.get_ydata())
    points = from_frame.containers[0].lines[0]
    np.testing.assert_array_equal(points.get_ydata(), [r["a2"] for r in rows])
    assert figures.plot_a456(pd.DataFrame(rows)).axes[0].containers[0].get_label() == "$a_4$"
    no_theory = figures.plot_a3(rows, {}).axes[0]
    assert [line for line in no_theory.get_lines() if not line.get_label().startswith("_")] == []  # {}: no theory


@pytest.mark.parametrize("name", ["fig5_distribution", "fig6_tail"])
def test_multi_panel_figures_read_at_9_pt_on_the_site(data, name, tmp_path):
    """The site shows every figure at the width of its text column (PAGE_WIDTH inches at a 1300 px
    window), so each font shows at fontsize * PAGE_WIDTH / saved width: at least 9 pt, and at
    least MIN_FONT pt in print."""
    from matplotlib.image import imread
    from matplotlib.text import Text

    from sonine.report import style

    _, theory, tails, analyses = data
    fig = figures.plot_distribution(analyses) if name == "fig5_distribution" else figures.plot_tail(tails, theory)
    png = figures.save(fig, tmp_path, name)[0]  # drawn: the tick labels exist
    width_in = imread(png).shape[1] / style.RC["savefig.dpi"]
    assert width_in <= style.PAGE_WIDTH
    texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    assert len(texts) > 20  # tick labels, axis labels, titles, legend entries
    smallest = min(t.get_fontsize() for t in texts)
    assert smallest >= style.MIN_FONT == 9.0
    assert smallest * style.PAGE_WIDTH / width_in >= 9.0
