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
    """

    label: str
    settle_s: float
    cross_fa: float
    cross_fs: float
    failed: int


def pareto_figure(points: list[ParetoPoint], path: Path, title: str = "") -> Path:
    """Both panels (module docstring), each point labelled; written to ``path``."""
    fig, axes = canvas.new_figure((10.0, 4.4), 1, 2, margins={
        "left": 0.08, "right": 0.98, "bottom": 0.13, "top": 0.88, "wspace": 0.25})
    panels = (("cross_fa", "fa peak error after an fs event (V)"),
              ("cross_fs", "fs peak error after an fa event (rad)"))
    for ax, (key, ylabel) in zip(axes[0], panels, strict=True):
        for i, p in enumerate(points):
            y = getattr(p, key)
            if not (math.isfinite(p.settle_s) and math.isfinite(y) and y > 0):
                continue
            colour = canvas.RUN_COLOURS[i % len(canvas.RUN_COLOURS)]
            ax.plot(p.settle_s, y, "o", color=colour, ms=7)
            ax.annotate(p.label, (p.settle_s, y), textcoords="offset points",
                        xytext=(6, 4), fontsize=8)
        ax.set_yscale("log")
        ax.set_xlabel("median slowest settle time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    canvas.save(fig, path)
    return path
