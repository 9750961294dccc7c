"""One figure style for every sonine figure: sizes, fonts, colours, markers, saving.

Matplotlib only, Agg-safe (nothing here opens a window).  Labels use mathtext.
Colours are the Okabe-Ito palette (distinguishable with colour-vision
deficiencies); each theory and each highlighted eps has one fixed colour, so the
same curve looks the same in every figure.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
from pathlib import Path

import matplotlib as mpl
import numpy as np

__all__ = [
    "RC",
    "COLORS",
    "THEORY_STYLE",
    "DSMC_STYLE",
    "EXACT_STYLE",
    "EXACT_LABEL",
    "EPS_COLORS",
    "ORDER_CMAP",
    "SINGLE",
    "WIDE",
    "PAGE_WIDTH",
    "MIN_FONT",
    "style",
    "styled",
    "new_axes",
    "new_grid",
    "eps_color",
    "save_figure",
]

COLORS = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
    "grey": "#7f7f7f",
}

#: Width in inches of the documentation site's text column at a 1300 px browser window
#: (753 CSS px beside the scroll bar, at 96 CSS px per inch).  The page scales a figure to
#: this width, so a figure at most this wide shows every font at least at its point size there.
PAGE_WIDTH = 7.8

#: The smallest font size in points of any text in a figure.
MIN_FONT = 9.0

#: Figure sizes in inches: one panel, and a multi-panel grid (3 rows of 2, narrower than
#: PAGE_WIDTH, so that its 9-11 pt text is read at 100 % on the site).
SINGLE = (5.0, 3.6)
WIDE = (7.5, 8.4)

RC = {
    "figure.dpi": 100,
    "savefig.dpi": 200,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.05,
    "font.size": 10,
    "axes.labelsize": 11,
    "axes.titlesize": 10,
    "legend.fontsize": MIN_FONT,
    "legend.frameon": True,  # framed: the legends of Figs. 1, 3, 6 and 7 lie over curves
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "xtick.minor.visible": True,
    "ytick.minor.visible": True,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.4,
    "lines.markersize": 4,
    "errorbar.capsize": 1.5,
    "mathtext.fontset": "dejavusans",
    "axes.formatter.use_mathtext": False,
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
}

#: DSMC points: black symbols with error bars.
DSMC_STYLE = {"color": COLORS["black"], "fmt": "o", "ms": 3.2, "mfc": "white", "mew": 0.9, "elinewidth": 0.9,
              "capsize": 1.5, "zorder": 5}

#: The theories of Figs. 1-2 and 6 (label, colour, line style).
THEORY_STYLE = {
    "a2_vne": {"label": "linear $a_2$ (van Noije & Ernst)", "color": COLORS["sky"], "ls": "--"},
    "a2_nonlinear": {"label": "non-linear $a_2$", "color": COLORS["green"], "ls": "-."},
    "a2a3_linear": {"label": "$a_2$–$a_3$ theory (linear)", "color": COLORS["vermillion"], "ls": "-"},
    "a2a3_nonlinear": {"label": "$a_2$–$a_3$ theory (non-linear)", "color": COLORS["blue"], "ls": ":"},
    "b_maxwell": {"label": r"(eq:tail), Maxwellian $\mu_2$", "color": COLORS["sky"], "ls": "--"},
    "b_a2a3": {"label": r"(eq:tail), $\mu_2$ of the $a_2$–$a_3$ theory", "color": COLORS["vermillion"], "ls": "-"},
    "b_exact": {"label": r"(eq:tail), exact $\mu_2$", "color": COLORS["purple"], "ls": "-"},
}

#: The exact solution of the HCS Boltzmann equation: one look in every figure.
#: Drawn above the DSMC points (zorder 6 > 5), thin, so it stays visible where DSMC agrees with it.
EXACT_STYLE = {"color": COLORS["purple"], "ls": "-", "lw": 1.2, "alpha": 0.9, "zorder": 6}
EXACT_LABEL = "exact (Boltzmann solver)"

#: The highlighted restitution values of Figs. 4-5 and their colours.
EPS_COLORS = {
    0.9: COLORS["blue"],
    0.7: COLORS["green"],
    0.5: COLORS["orange"],
    0.3: COLORS["vermillion"],
    0.1: COLORS["purple"],
}

#: Colour map for the hierarchy order k0 (Fig. 7).
ORDER_CMAP = "viridis"


def eps_color(eps: float) -> str:
    """The fixed colour of a highlighted eps (grey for any other)."""
    for key, value in EPS_COLORS.items():
        if abs(float(eps) - key) < 1e-6:
            return value
    return COLORS["grey"]


@contextlib.contextmanager
def style():
    """Context in which new figures get sonine's rcParams."""
    with mpl.rc_context(RC):
        yield


def styled(draw):
    """Decorator: ``draw`` runs inside :func:`style` when it makes its own Figure (its ``ax`` or
    ``axes`` argument None or absent), so that the labels, titles and legends it adds get these
    fonts too, not only the Axes; drawing on Axes the caller gives keeps the caller's rcParams."""
    signature = inspect.signature(draw)

    @functools.wraps(draw)
    def wrapper(*args, **kwargs):
        given = signature.bind_partial(*args, **kwargs).arguments
        if given.get("ax") is None and given.get("axes") is None:
            with style():
                return draw(*args, **kwargs)
        return draw(*args, **kwargs)

    return wrapper


def new_axes(ax=None, figsize=SINGLE):
    """``ax`` itself, or the Axes of a new styled Figure (pyplot-free, so nothing is ever shown)."""
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    with style():
        fig = Figure(figsize=figsize, layout="constrained")
        return fig.add_subplot()


def new_grid(nrows: int, ncols: int, axes=None, figsize=WIDE, sharex=False, sharey=False):
    """``axes`` (as a 2-d array) or a new styled Figure's grid of Axes."""
    if axes is not None:
        return np.asarray(axes, dtype=object).reshape(nrows, ncols)
    from matplotlib.figure import Figure

    with style():
        fig = Figure(figsize=figsize, layout="constrained")
        grid = fig.subplots(nrows, ncols, sharex=sharex, sharey=sharey, squeeze=False)
    return grid


def save_figure(fig, out_dir, name: str) -> list[Path]:
    """Save ``fig`` as DIR/NAME.png (raster) and DIR/NAME.pdf (vector); returns both paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    with style():
        for ext in ("png", "pdf"):
            path = out / f"{name}.{ext}"
            fig.savefig(path, metadata={"Creator": "sonine"})
            paths.append(path)
    return paths
