"""A sweep's figures (PNG): pass/fail over two varied axes; metrics against each varied value.

* ``pass_map_<a>__<b>.png``: one marker per distinct ``(a, b)``, coloured by the fraction
  of its members that passed (the other varied fields, samples and repetitions pooled);
  for the first pairs of varied fields.
* ``metrics_<a>.png``: each fault's error after settling and the slowest settle time of
  every member against the varied field ``a``, passed members green, failed red.

Categorical values (strings, lists) are placed at equal spacing with their labels.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np

from testbed.sweep.spec import Sweep

__all__ = ["slowest_settle", "write_plots"]

MAX_PAIR_MAPS = 3
PASS_COLOUR, FAIL_COLOUR = "tab:green", "tab:red"


def _axis(values: list) -> tuple[np.ndarray, list[str] | None]:
    """Positions for the values, and tick labels when they are categorical."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float), None
    labels = sorted({str(v) for v in values})
    return np.array([labels.index(str(v)) for v in values], dtype=float), labels


#: A categorical tick label longer than this is cut (a table of sensors' settings, say):
#: whole, such labels take the figure's room and the axes collapse.
MAX_TICK_LABEL = 28


def _tick_label(index: int, label: str) -> str:
    """``label`` whole when short, else numbered and cut (``[2] {'motor_angle': {'n…``)."""
    if len(label) <= MAX_TICK_LABEL:
        return label
    head = f"[{index + 1}] "
    return head + label[:MAX_TICK_LABEL - len(head) - 1] + "\u2026"


def _label_axis(ax, which: str, labels: list[str] | None, title: str) -> None:
    getattr(ax, f"set_{which}label")(title)
    if labels is not None:
        ticks = [_tick_label(i, label) for i, label in enumerate(labels)]
        getattr(ax, f"set_{which}ticks")(range(len(labels)), ticks, rotation=20)


def slowest_settle(row: dict) -> float | None:
    """The longest settle time of a member's fault events; ``inf`` if one never settled."""
    times = [v for k, v in row.items() if k.startswith("settle_s.")]
    if not times:
        return None
    return float("inf") if any(t is None for t in times) else max(times)


def _file_safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _pass_map(rows: list[dict], a: str, b: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    cells: dict[tuple, list[bool]] = {}
    for r in rows:
        cells.setdefault((r[a], r[b]), []).append(bool(r["pass"]))
    keys = list(cells)
    x, xl = _axis([k[0] for k in keys])
    y, yl = _axis([k[1] for k in keys])
    frac = np.array([np.mean(cells[k]) for k in keys])
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    sc = ax.scatter(x, y, c=frac, cmap="RdYlGn", vmin=0, vmax=1, s=120, edgecolors="k")
    fig.colorbar(sc, ax=ax, label="fraction of members that passed")
    for xi, yi, k in zip(x, y, keys, strict=True):
        ax.annotate(f"{sum(cells[k])}/{len(cells[k])}", (xi, yi), textcoords="offset points",
                    xytext=(0, 10), ha="center", fontsize=7)
    _label_axis(ax, "x", xl, a)
    _label_axis(ax, "y", yl, b)
    ax.set_title(f"members passed (of all at each point)\nover {a} and {b}", fontsize=9)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _metric_plot(rows: list[dict], column: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    faults = sorted({k.split(".", 1)[1] for r in rows for k in r
                     if k.startswith("error_after_settling.")})
    metrics = [(f"error_after_settling.{f}", f"{f}: error after settling") for f in faults]
    metrics.append(("slowest_settle", "slowest settle time (s)"))
    x, labels = _axis([r[column] for r in rows])
    passed = np.array([bool(r["pass"]) for r in rows])
    fig, axes = plt.subplots(len(metrics), 1, figsize=(6, 2.4 * len(metrics)), sharex=True,
                             constrained_layout=True, squeeze=False)
    for ax, (key, title) in zip(axes[:, 0], metrics, strict=True):
        v = np.array([(slowest_settle(r) if key == "slowest_settle" else r.get(key))
                      for r in rows], dtype=float)  # None -> nan: not drawn
        for mask, colour, name in ((passed, PASS_COLOUR, "pass"), (~passed, FAIL_COLOUR, "fail")):
            ax.scatter(x[mask], v[mask], c=colour, s=14, label=name)
        finite = v[np.isfinite(v)]
        if key != "slowest_settle" and finite.size and finite.min() > 0:
            ax.set_yscale("log")
        ax.set_ylabel(title)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    _label_axis(axes[-1, 0], "x", labels, column)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_plots(sweep: Sweep, rows: list[dict], folder: Path) -> list[Path]:
    """Write the sweep's PNG figures into ``folder``; the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    if not rows:
        return written
    pairs = itertools.islice(itertools.combinations(sweep.varied, 2), MAX_PAIR_MAPS)
    for a, b in pairs:
        path = folder / f"pass_map_{_file_safe(a)}__{_file_safe(b)}.png"
        _pass_map(rows, a, b, path)
        written.append(path)
    for column in sweep.varied:
        path = folder / f"metrics_{_file_safe(column)}.png"
        _metric_plot(rows, column, path)
        written.append(path)
    return written
