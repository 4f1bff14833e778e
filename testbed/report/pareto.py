"""The Pareto figure of issue 17: slowest settle time against peak cross-coupling.

Each point is one design or filter on a set of runs (the held-out test set,
``scenarios/benchmark/test.toml``): its x the median over the members of the slowest
settle time over the member's fault events (an event that never settled counts the time
to the next event, the most it could take: :func:`testbed.tune.objective.member_terms`),
its y the median over the members of the peak error of one fault's estimate within
``transient_s`` of an event of the other (left: ``fa`` after ``fs`` events, in V; right:
``fs`` after ``fa`` events, in rad).  Lower-left is better on both panels.  The points
come from :func:`testbed.tune.compare.pareto_points`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from testbed.report import canvas

__all__ = ["ParetoPoint", "pareto_figure"]


@dataclass(frozen=True)
class ParetoPoint:
    """One labelled point: medians over the members (``nan``: no member had the figure).

    Attributes
    ----------
    label : str
    settle_s : float
        Median slowest settle time (s).
    cross_fa, cross_fs : float
        Median peak ``fa`` error after ``fs`` events (V), ``fs`` error after ``fa`` (rad).
    failed : int
        Members whose run failed (left out of the medians).
    settled_median_s : float
        Median settle time of the events that settled (s).
    settled : (int, int)
        Events that settled, events.
    """

    label: str
    settle_s: float
    cross_fa: float
    cross_fs: float
    failed: int
    settled_median_s: float = float("nan")
    settled: tuple[int, int] = (0, 0)


def pareto_figure(points: list[ParetoPoint], path: Path, title: str = "", *,
                  x: str = "settle_s") -> Path:
    """Both panels (module docstring), each point numbered and named in the legend below
    (numbers, not names, beside the points: close points stay readable); written to
    ``path``.

    ``x = "settled_median_s"`` puts the median settle time of the events that settled on
    the x axis instead (for a set where most events never settle, as the test set), the
    label then giving how many settled."""
    from matplotlib import colormaps

    colours = colormaps["tab10"].colors
    fig, axes = canvas.new_figure((12.0, 5.6), 1, 2, margins={
        "left": 0.08, "right": 0.98, "bottom": 0.27, "top": 0.92, "wspace": 0.24})
    panels = (("cross_fa", "fa peak error after an fs event (V)"),
              ("cross_fs", "fs peak error after an fa event (rad)"))
    xlabel = ("median settle time of the events that settled (s)" if x == "settled_median_s"
              else "median slowest settle time (s)")
    for ax, (key, ylabel) in zip(axes[0], panels, strict=True):
        xs = []
        for i, p in enumerate(points):
            px, y = getattr(p, x), getattr(p, key)
            if not (math.isfinite(px) and math.isfinite(y) and y > 0):
                continue
            xs.append(px)
            label = f"{i + 1} {p.label}" + (f" ({p.settled[0]}/{p.settled[1]} settled)"
                                             if x == "settled_median_s" else "")
            ax.plot(px, y, "o", color=colours[i % len(colours)], ms=8, label=label)
            ax.annotate(str(i + 1), (px, y), textcoords="offset points", xytext=(5, 3),
                        fontsize=8, fontweight="bold")
        if xs:
            ax.set_xlim(0.0, max(xs) * 1.15)
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    canvas.figure_legend(fig, axes, ncols=3, fixed=True)
    if title:
        fig.suptitle(title, fontsize=10)
    canvas.save(fig, path)
    return path
