"""The leaderboard's figures: detection delays per class, missed and false-alarm rates."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from testbed.diagnosis.classes import CLASSES

__all__ = ["write_plots"]


def _estimators(results: dict[int, dict]) -> list[str]:
    return list(next(iter(results.values()))["estimators"])


def _colour(name: str, j: int) -> tuple[float, float, float]:
    """The estimator's colour of the recording and the report (Tableau for the others)."""
    import matplotlib

    from testbed.recording.styles import ESTIMATOR_COLOURS

    rgb = ESTIMATOR_COLOURS.get(name)
    if rgb is None:
        return matplotlib.colormaps["tab10"](3 + j % 7)[:3]
    return tuple(c / 255 for c in rgb)


def _delays_figure(classes: dict[int, str], results: dict[int, dict], path: Path) -> None:
    import matplotlib.pyplot as plt

    names = _estimators(results)
    present = [c for c in CLASSES if c in set(classes.values()) and c != "none"]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(present) * len(names) / 2), 4.2),
                           constrained_layout=True)
    width = 0.8 / len(names)
    for j, name in enumerate(names):
        data = [[1e3 * d for i, r in results.items() if classes[i] == cls
                 for d in r["estimators"][name]["delay_s"] if d is not None]
                or [np.nan] for cls in present]
        pos = np.arange(len(present)) + (j - (len(names) - 1) / 2) * width
        box = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True,
                         showfliers=True, flierprops={"markersize": 2})
        for patch in box["boxes"]:
            patch.set_facecolor(_colour(name, j))
            patch.set_alpha(0.6)
        ax.plot([], [], "s", color=_colour(name, j), label=name)
    ax.set_xticks(np.arange(len(present)), present, rotation=30, ha="right")
    ax.set_yscale("symlog", linthresh=10.0)  # ms; a delay of 0 (continuing) stays drawn
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("detection delay [ms]")
    ax.set_title("Detection delay per fault class (test set, detected episodes)")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _rates_figure(rows: list[dict], path: Path) -> None:
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r["estimator"] for r in rows))
    present = [c for c in dict.fromkeys(r["fault_class"] for r in rows)]
    def rate(n: str, c: str) -> float:
        value = next((r["missed_rate"] for r in rows
                      if r["estimator"] == n and r["fault_class"] == c), None)
        return np.nan if value is None else value  # no episode (fault-free): blank

    missed = np.array([[rate(n, c) for c in present] for n in names], dtype=float)
    fa = [next(r["false_alarms_per_hour"] or 0.0 for r in rows
               if r["estimator"] == n and r["fault_class"] == "all") for n in names]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6), constrained_layout=True,
                                 gridspec_kw={"width_ratios": [3, 1]})
    im = a1.imshow(100 * missed, cmap="Reds", vmin=0, vmax=100, aspect="auto")
    a1.set_xticks(range(len(present)), present, rotation=30, ha="right")
    a1.set_yticks(range(len(names)), names)
    for (i, j), v in np.ndenumerate(100 * missed):
        a1.text(j, i, "-" if np.isnan(v) else f"{v:.0f}", ha="center", va="center",
                fontsize=7)
    a1.set_title("missed episodes [%] (test set)")
    fig.colorbar(im, ax=a1, shrink=0.8)
    a2.barh(range(len(names)), fa, color="tab:gray")
    a2.set_yticks(range(len(names)), names)
    a2.invert_yaxis()
    a2.set_xlabel("false alarms per hour")
    a2.set_title("all classes")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_plots(classes: dict[int, str], results: dict[int, dict], rows: list[dict],
                folder: Path) -> list[Path]:
    """``delays.png`` and ``rates.png`` in ``folder`` (created); their paths."""
    import matplotlib

    matplotlib.use("Agg")
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / "delays.png", folder / "rates.png"]
    _delays_figure(classes, results, paths[0])
    _rates_figure(rows, paths[1])
    return paths
