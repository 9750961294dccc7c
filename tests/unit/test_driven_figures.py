"""The driven report's a2, a3 figures: panel (a) on the state's own scale, panel (b) beside the cooling state."""
import numpy as np
import pytest

from sonine.report.driven import _plot_coefficient, driven_theory
from sonine.theory.states import as_state


@pytest.mark.parametrize("k", [2, 3])
def test_own_scale_and_the_cooling_state_beside(k):
    state = as_state("white-noise", None)
    grid = np.round(np.arange(0.1, 1.0 + 1e-9, 0.01), 6)
    theory = driven_theory(grid, 3, state)
    rows = [{"eps": e, f"a{k}": float(theory[f"a2a3_linear_a{k}"][i]), f"a{k}_err": 2e-4}
            for e in (0.2, 0.5, 0.8) for i in [int(np.argmin(np.abs(grid - e)))]]
    ax = _plot_coefficient(rows, theory, k)
    bx = ax.figure.axes[1]
    own = np.concatenate([theory[f"a2a3_linear_a{k}"], theory[f"a2a3_nonlinear_a{k}"]])
    lo, hi = ax.get_ylim()
    # (a) spans the state's curves with a margin, not the cooling state's much larger a3
    assert lo <= own.min() and hi >= own.max()
    assert hi - lo <= 1.5 * (max(own.max(), 0.0) - min(own.min(), 0.0))
    # (b) holds the cooling state's a2-a3 curve
    hcs = theory[f"hcs_a2a3_a{k}"]
    blo, bhi = bx.get_ylim()
    assert blo <= hcs.min() and bhi >= hcs.max()
    if k == 3:  # the case that motivated the two panels: the cooling state's a3 is ~14x larger at eps = 0.1
        assert (hi - lo) < 0.25 * (bhi - blo)
