"""Old home of the summary's numbers and text: they live in :mod:`sonine.report.compare`,
:mod:`sonine.report.claims`, :mod:`sonine.report.exact` and :mod:`sonine.report.render`.
A name read from here is the new one, with a DeprecationWarning that names its new module."""

from sonine.stats._moved import forward

_MOVED = {
    "sonine.report.compare": ("K_SIGMA", "SIGNIFICANT", "agreement", "hierarchy_convergence", "tail_comparison"),
    "sonine.report.claims": ("COMPARISONS", "theory_agreement", "a3_versus_a2", "high_order_growth",
                             "inconsistent_eps", "summary_numbers"),
    "sonine.report.exact": ("EXACT_REL", "EXACT_ABS", "REL_FLOOR", "HIERARCHY_AGREE", "EXACT_THEORIES", "DELTA_TOL",
                            "theory_versus_exact", "hierarchy_versus_exact", "dsmc_offset", "finite_n_scaling",
                            "tail_delta", "exact_tail", "exact_numbers"),
    "sonine.report.render": ("render_summary",),
}

__getattr__ = forward(__name__, {name: module for module, names in _MOVED.items() for name in names})
