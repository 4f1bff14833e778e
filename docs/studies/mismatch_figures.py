"""Figures and tables of the plant/model mismatch study (README, "How far from its model").

Reads the tables written by

    testbed sweep scenarios/sweeps/mismatch_parameters.toml --workers 2
    testbed sweep scenarios/sweeps/unmodelled_effects.toml --workers 2

and writes ``docs/figures/mismatch_parameters.png`` and the markdown tables printed on
stdout (pasted into the README). Usage::

    python docs/studies/mismatch_figures.py [runs/sweeps]
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

ROOT = Path(__file__).resolve().parents[2]
ESTIMATORS = (("ts", "-", "T-S observer"), ("ekf", "--", "EKF"), ("kalman", ":", "Kalman"))
FAULTS = (("fa", "V", "actuator fault fa"), ("fs", "rad", "sensor fault fs"))


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _num(row: dict, key: str) -> float | None:
    value = row.get(key, "")
    return float(value) if value not in ("", None) else None


def parameter_curves(rows: list[dict]) -> dict[str, list[tuple[float, dict]]]:
    """``parameter -> [(factor, row), ...]`` sorted by factor, the nominal row in every one."""
    nominal = next(r for r in rows if json.loads(r["plant.perturb.scale"]) == {})
    curves: dict[str, list[tuple[float, dict]]] = {}
    for r in rows:
        scale = json.loads(r["plant.perturb.scale"])
        for name, factor in scale.items():
            curves.setdefault(name, []).append((float(factor), r))
    for pts in curves.values():
        pts.append((1.0, nominal))
        pts.sort(key=lambda p: p[0])
    return curves


def plot_parameters(curves: dict, path: Path) -> None:
    """Error after settling of each fault estimate against each parameter's factor."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (fault, unit, label) in zip(axes, FAULTS, strict=True):
        for i, (name, pts) in enumerate(sorted(curves.items())):
            if name == "com_distance":  # identical to link_mass: only m g h enters
                continue
            curve = "link_mass = com_distance (m g h)" if name == "link_mass" else name
            x = [100 * (f - 1) for f, _ in pts]
            for est, style, _ in ESTIMATORS[:2]:
                y = [_num(r, f"{est}.error_after_settling.{fault}") for _, r in pts]
                ax.plot(x, y, style, color=colours[i % len(colours)], marker="o", ms=3,
                        label=curve if est == "ts" else None)
        ax.set_yscale("log")
        ax.set_xlabel("plant parameter - model parameter (%)")
        ax.set_ylabel(f"max |error| after settling ({unit})")
        ax.set_title(f"{label}: T-S observer (solid), EKF (dashed)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper center")
    fig.suptitle("Paper scenario, one plant parameter perturbed at a time; observer on the "
                 "nominal model", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(v: float | None) -> str:
    return "never" if v is None else f"{v:.3g}"


def parameter_table(curves: dict) -> str:
    """At +-5 %: each estimator's error after settling of fa and fs, and ts's slowest settle."""
    lines = ["| parameter | factor | ts fa (V) | ts fs (rad) | ts slowest settle (s) | "
             "EKF fa | EKF fs | Kalman fa | Kalman fs |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, pts in sorted(curves.items()):
        for factor, r in pts:
            if abs(factor - 1) < 1e-9 or abs(abs(factor - 1) - 0.05) > 1e-9:
                continue
            cells = [_fmt(_num(r, f"ts.error_after_settling.{f}")) for f, _, _ in FAULTS]
            cells.append(_fmt(_num(r, "ts.slowest_settle_s")))
            for est in ("ekf", "kalman"):
                cells += [_fmt(_num(r, f"{est}.error_after_settling.{f}")) for f, _, _ in FAULTS]
            lines.append(f"| {name} | {factor:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def effects_table(rows: list[dict]) -> str:
    """Unmodelled effects: each estimator's error after settling and ts's verdict."""
    lines = ["| plant effect | ts fa (V) | ts fs (rad) | ts slowest settle (s) | EKF fa | "
             "EKF fs | paper bounds |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        effect = json.loads(r["plant.perturb"])
        name = ", ".join(f"{k} = {v}" for k, v in effect.items()) or "none (nominal)"
        cells = [_fmt(_num(r, f"ts.error_after_settling.{f}")) for f, _, _ in FAULTS]
        cells.append(_fmt(_num(r, "ts.slowest_settle_s")))
        cells += [_fmt(_num(r, f"ekf.error_after_settling.{f}")) for f, _, _ in FAULTS]
        cells.append("pass" if r["pass"] == "true" else "fail")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    sweeps = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "runs" / "sweeps"
    params = _rows(sweeps / "mismatch_parameters" / "table.csv")
    curves = parameter_curves(params)
    out = ROOT / "docs" / "figures" / "mismatch_parameters.png"
    plot_parameters(curves, out)
    print(f"wrote {out}\n")
    print(parameter_table(curves))
    effects = sweeps / "unmodelled_effects" / "table.csv"
    if effects.is_file():
        print()
        print(effects_table(_rows(effects)))


if __name__ == "__main__":
    main()
