"""A finished tune's outputs: a settings file per estimator, ``tune.md`` and a plot.

``settings/<name>.toml``: the best trial's settings as a ``[settings]`` table and a
``[provenance]`` table (tune file, design set, budget, objective, best trial number and
value, Optuna version, date): the form of ``testbed/estimators/tuned/<name>.toml``, where
a shipped tuned file is copied. ``tune.md``: per estimator the best settings, the search
space, the best trial's objective terms on the design members, and the best trials.
``objective.png``: the objective of every trial and the best so far, per estimator.
"""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path
from typing import Any

from testbed.tune.objective import member_terms
from testbed.tune.run import StudyResult
from testbed.tune.spec import TuneSpec

__all__ = ["provenance", "toml_text", "write_outputs"]


def toml_text(top: dict[str, Any], tables: dict[str, dict[str, Any]], header: str = "") -> str:
    """A TOML document: ``top``'s keys, then one ``[name]`` table each
    (:func:`testbed.toml_out.dumps`)."""
    from testbed.toml_out import dumps

    return dumps({**top, **tables}, header)


def _relative(path: Path) -> str:
    from testbed.scenario import REPO_ROOT

    try:
        return str(Path(path).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(Path(path).resolve())


def provenance(spec: TuneSpec, study: StudyResult, date: str | None = None) -> dict[str, Any]:
    """Where a settings file came from (the ``[provenance]`` table)."""
    import optuna

    n, m = len(study.trials), len(spec.design.members)
    return {
        "estimator": study.space.spec if study.space.name == study.space.spec
        else study.space.name,
        "tune_file": _relative(spec.path),
        "design_set": _relative(spec.design.path),
        "design_members": m,
        "trials": n,
        "budget": f"{n} trials x {m} design members = {n * m} runs",
        "objective": spec.objective.describe(),
        "sampler": f"optuna TPESampler, seed {spec.seed}, reseeded per trial",
        "search_space": study.space.describe(),
        "best_trial": study.best["number"],
        "best_value": float(study.best["value"]),
        "optuna_version": optuna.__version__,
        "date": date or _dt.date.today().isoformat(),
    }


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _mean_terms(spec: TuneSpec, trial: dict) -> dict[str, float | None]:
    terms = [member_terms(m, spec.objective) for m in trial["members"]]
    ok = [t for t in terms if t is not None]
    out: dict[str, float | None] = {k: (sum(t[k] for t in ok) / len(ok) if ok else None)
                                    for k in ("settle", "steady", "cross")}
    out["failed"] = float(len(terms) - len(ok))
    return out


def _markdown(spec: TuneSpec, studies: dict[str, StudyResult]) -> str:
    first = next(iter(studies.values()))
    lines = [f"# Tune `{spec.name}`", "", spec.description, "",
             f"Design set `{_relative(spec.design.path)}` ({len(spec.design.members)} members); "
             f"{len(first.trials)} trials per estimator; seed {spec.seed}.", "",
             f"Objective: {spec.objective.describe()}.", "",
             "| estimator | best trial | objective | mean slowest settle (s) | mean steady / step "
             "| mean cross / step | failed members |", "|---|---|---|---|---|---|---|"]
    for name, s in studies.items():
        t = _mean_terms(spec, s.best)
        cells = ["-" if t[k] is None else f"{t[k]:.3g}" for k in ("settle", "steady", "cross")]
        lines.append(f"| {name} | {s.best['number']} | {s.best['value']:.4g} | "
                     f"{' | '.join(cells)} | {t['failed']:.0f} |")
    for name, s in studies.items():
        lines += ["", f"## {name}", "", "| setting | searched | best |", "|---|---|---|"]
        lines += [f"| `{k}` | {rng} | {s.best['settings'].get(k)!r} |"
                  for k, rng in s.space.describe().items()]
        lines += ["", "Best five trials:", "", "| trial | objective | settings |", "|---|---|---|"]
        for t in sorted(s.trials, key=lambda r: (r["value"], r["number"]))[:5]:
            text = ", ".join(f"{k}={_short(v)}" for k, v in t["settings"].items())
            lines.append(f"| {t['number']} | {t['value']:.4g} | {text} |")
    return "\n".join(lines) + "\n"


def _short(v: Any) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _plot(studies: dict[str, StudyResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    for name, s in studies.items():
        x = [t["number"] for t in s.trials]
        y = [t["value"] for t in s.trials]
        best = [min(y[: i + 1]) for i in range(len(y))]
        (line,) = ax.plot(x, best, label=f"{name} (best so far)")
        ax.scatter(x, y, s=12, color=line.get_color(), alpha=0.5)
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (mean over design members)")
    ax.legend()
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    os.replace(tmp, path)


def write_outputs(spec: TuneSpec, studies: dict[str, StudyResult], out_dir: Path,
                  date: str | None = None) -> dict[str, Path]:
    """Write ``settings/<name>.toml`` per estimator, ``tune.md`` and ``objective.png``;
    return the settings files by estimator."""
    folder = out_dir / "settings"
    folder.mkdir(exist_ok=True)
    written = {}
    for name, s in studies.items():
        header = (f"Tuned settings of {name}, written by `testbed tune {_relative(spec.path)}`"
                  "\n(testbed/tune/); the [provenance] table says where they come from.")
        text = toml_text({}, {"settings": s.best["settings"],
                              "provenance": provenance(spec, s, date)}, header)
        written[name] = folder / f"{name}.toml"
        _write(written[name], text)
    _write(out_dir / "tune.md", _markdown(spec, studies))
    _plot(studies, out_dir / "objective.png")
    return written
