r"""The scaled velocity distribution f~(c) from DSMC speed histograms, and its high-energy tail.

- :mod:`sonine.analysis.distribution`: f~(c) and f~(c)/phi(c) with errors from a
  speed histogram (exact shell volumes), truncated Sonine forms (eq:Sonexp),
  histogram moments, chi^2 against a model.
- :mod:`sonine.analysis.tail`: the crossover speed c*, the automatic tail
  window and the fit f~ ~ B exp(-b c), and b(eps) of (eq:tail).
- :mod:`sonine.analysis.synthetic`: distributions with a known exponential
  tail, for tests and demonstrations.

No plotting and no I/O here (figures live in :mod:`sonine.report`).
"""

from sonine.analysis.distribution import (
    Distribution,
    chi2_against,
    distribution_from_histogram,
    histogram_moments,
    maxwell_bin_probabilities,
    maxwellian,
    rebin,
    shell_volumes,
    sonine_ratio,
)
from sonine.analysis.tail import (
    TAIL_RULES,
    Crossover,
    TailAnalysis,
    TailFit,
    analyse_tail,
    crossover_speed,
    data_end,
    fit_exponential_tail,
    predicted_tail_exponents,
    tail_window,
)

__all__ = [
    "Distribution",
    "chi2_against",
    "distribution_from_histogram",
    "histogram_moments",
    "maxwell_bin_probabilities",
    "maxwellian",
    "rebin",
    "shell_volumes",
    "sonine_ratio",
    "TAIL_RULES",
    "Crossover",
    "TailAnalysis",
    "TailFit",
    "analyse_tail",
    "crossover_speed",
    "data_end",
    "fit_exponential_tail",
    "predicted_tail_exponents",
    "tail_window",
]
