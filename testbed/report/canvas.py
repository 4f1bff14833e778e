"""The Agg canvas of the report's figures and what every figure shares.

Each figure is drawn into a file with the Agg canvas (no pyplot, no global state);
matplotlib is imported only when a figure is drawn. Figures are written through
:func:`save` (the tests replace it to inspect a figure instead of writing it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from testbed.plant.signals import FaultWindow

__all__ = ["DPI", "FAULT_COLOURS", "RUN_COLOURS", "blank_figure", "figure_legend", "new_figure",
           "save", "shade"]

DPI = 110
FAULT_COLOURS = ("tab:red", "tab:purple", "tab:olive", "tab:cyan")
RUN_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:brown", "tab:pink", "tab:gray")



def new_figure(
    figsize: tuple[float, float],
    nrows: int = 1,
    ncols: int = 1,
    *,
    margins: dict[str, float] | None = None,
    **kw: Any,
):
    """A figure drawn by the Agg canvas, outside pyplot (no global state).

    With ``margins`` (``subplots_adjust`` fractions) the layout is fixed, about 1.5 x
    faster to render than matplotlib's constrained layout, which is kept for the one
    figure whose content varies most (``main.png``).
    """
    fig = blank_figure(figsize, constrained=not margins)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    if margins:
        fig.subplots_adjust(**margins)
    return fig, axes


def blank_figure(figsize: tuple[float, float], *, constrained: bool = False):
    """A figure without axes on the Agg canvas (matplotlib's constrained layout, or none)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained" if constrained else None)
    FigureCanvasAgg(fig)
    return fig


def shade(ax, windows: list[FaultWindow], fault_names: tuple[str, ...], only: str | None = None):
    """Shade each fault window, one colour per fault channel, labelled once per channel."""
    seen: set[str] = set()
    for w in windows:
        if only is not None and w.name != only:
            continue
        j = fault_names.index(w.name) if w.name in fault_names else len(fault_names)
        ax.axvspan(
            w.onset_s,
            w.end_s,
            color=FAULT_COLOURS[j % len(FAULT_COLOURS)],
            alpha=0.10,
            lw=0,
            label=None if w.name in seen else f"{w.name} active",
        )
        seen.add(w.name)


def save(fig, path: Path) -> None:
    """Write ``fig`` as a PNG at :data:`DPI`."""
    fig.savefig(path, dpi=DPI)


def figure_legend(fig, axes, ncols: int = 4, *, fixed: bool = False) -> None:
    """One legend for the whole figure, below the axes: it never hides a curve.

    (``loc="best"`` inside the axes would also cost seconds on long runs.)
    """
    handles, labels = [], []
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if not handles:
        return
    ncols = min(ncols, len(labels))
    if fixed:
        fig.legend(
            handles,
            labels,
            loc="lower center",
            bbox_to_anchor=(0.5, 0.0),
            ncols=ncols,
            fontsize=8,
            frameon=False,
        )
    else:
        fig.legend(
            handles, labels, loc="outside lower center", ncols=ncols, fontsize=8, frameon=False
        )

