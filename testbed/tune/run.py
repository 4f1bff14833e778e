"""Running a tune: one Optuna study per estimator, trials evaluated on the sweep executors.

Every estimator gets the same budget: ``trials`` trials, each scored on every member of
the design set. Round ``n`` asks trial ``n`` of every study, runs all their (trial, member)
pairs on the executor at once, then tells each study its trial's objective
(:func:`testbed.tune.objective.objective`). Trial ``n``'s sampler is a
``TPESampler(seed=f(seed, n))``: its suggestion depends only on the tune's seed, ``n`` and
the study's completed trials, never on the executor, the worker count or an interruption.

Resumable: the studies live in ``journal.log`` (``JournalStorage(JournalFileBackend)``),
each member evaluation in ``rows.jsonl`` (the sweep's journal format, keyed by the hash of
the member's scenario with the trial's settings). A killed tune run again with the same
``--out`` keeps its completed trials, re-scores a trial left running with the settings it
was given (its evaluated members come from ``rows.jsonl``), and continues: the same trials,
the same best trial, as if it had not been stopped.
"""

from __future__ import annotations

import concurrent.futures as cf
import sys
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from testbed.errors import TuneError
from testbed.outdir import check_target
from testbed.sweep.executors import check_executor, open_executor
from testbed.sweep.spec import member_key
from testbed.sweep.table import JOURNAL, append_row, open_journal, read_journal
from testbed.tune.objective import member_objective, objective
from testbed.tune.space import Space, apply_settings, suggest
from testbed.tune.spec import TuneSpec
from testbed.tune.worker import evaluate_member

__all__ = ["OUTPUT_NAMES", "STUDY_JOURNAL", "StudyResult", "run_tune"]

STUDY_JOURNAL = "journal.log"
#: What a tune writes into its directory; an existing one may hold only these.
OUTPUT_NAMES = (STUDY_JOURNAL, JOURNAL, "tune.md", "objective.png", "settings")


@dataclass
class StudyResult:
    """One estimator's finished study: every trial ``(number, value, settings)`` and the
    members' metrics of each trial (for the report)."""

    space: Space
    trials: list[dict[str, Any]]
    best: dict[str, Any]


def check_out_dir(out_dir: Path) -> None:
    """Refuse an ``out_dir`` holding anything but a tune's outputs (by name and type)."""
    def ours(entry: Path) -> bool:
        if entry.is_symlink():
            return False
        if entry.name == "settings":
            return entry.is_dir()
        return entry.is_file() and (entry.name in OUTPUT_NAMES or entry.name.endswith(".tmp")
                                    or entry.name.startswith(STUDY_JOURNAL))
    check_target(out_dir, "--out", ours)


def _trial_seed(seed: int, number: int) -> int:
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


def _studies(spec: TuneSpec, spaces: list[Space], out_dir: Path) -> dict[str, Any]:
    """The studies in ``out_dir/journal.log``: loaded (their fingerprint checked) or new."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    path = out_dir / STUDY_JOURNAL
    existing = path.is_file()
    storage = JournalStorage(JournalFileBackend(str(path)))
    names = {s.study_name for s in storage.get_all_studies()} if existing else set()
    studies = {}
    for space in spaces:
        if space.name in names:
            study = optuna.load_study(study_name=space.name, storage=storage)
            if study.user_attrs.get("fingerprint") != spec.fingerprint():
                raise TuneError(f"--out {out_dir}: holds a tune of other estimators, design "
                                "set, objective, space or seed; use another --out")
        else:
            study = optuna.create_study(study_name=space.name, storage=storage,
                                        direction="minimize")
            study.set_user_attr("fingerprint", spec.fingerprint())
        studies[space.name] = study
    return studies


def _trial_settings(study, space: Space, number: int, seed: int) -> dict | None:
    """Trial ``number``'s settings: a new trial asked, a stale one's stored settings, or
    ``None`` when it is complete already."""
    import optuna
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    if number < len(trials):
        trial = trials[number]
        return None if trial.state == TrialState.COMPLETE else dict(trial.user_attrs["settings"])
    study.sampler = optuna.samplers.TPESampler(seed=_trial_seed(seed, number))
    trial = study.ask()
    if trial.number != number:
        raise TuneError(f"study {space.name}: trial {trial.number} asked, {number} expected "
                        "(the journal was edited?)")
    settings = suggest(trial, space)
    trial.set_user_attr("settings", settings)
    return settings


def _evaluate(executor, jobs: list[tuple], cached: dict, journal, bar) -> dict[str, dict]:
    """Each job ``(key, scenario, name)``: from the cache or run (bounded in flight);
    every result appended to the journal as it arrives."""
    results = {key: cached[key] for key, _, _ in jobs if key in cached}
    unique = {key: (key, scenario, name) for key, scenario, name in jobs}
    todo = iter([j for key, j in unique.items() if key not in results])
    bar.update(sum(1 for key, _, _ in jobs if key in results))
    pending: dict[cf.Future, str] = {}
    while True:
        while len(pending) < 2 * executor.capacity and (job := next(todo, None)) is not None:
            pending[executor.submit(evaluate_member, job[1], job[2])] = job[0]
        if not pending:
            return results
        done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        for future in done:
            key = pending.pop(future)
            results[key] = future.result()
            append_row(journal, {"key": key, **results[key]})
            bar.update(1)


def _round(spec: TuneSpec, spaces: list[Space], studies: dict, number: int, executor,
           cached: dict, journal, bar) -> None:
    """Trial ``number`` of every study: asked, every design member run, told."""
    jobs: dict[str, list[tuple]] = {}
    for space in spaces:
        settings = _trial_settings(studies[space.name], space, number, spec.seed)
        if settings is None:
            bar.update(len(spec.design.members))
            continue
        jobs[space.name] = []
        for m in spec.design.members:
            scenario = apply_settings(m.scenario, space, settings)
            jobs[space.name].append((f"{member_key(scenario)}.{space.name}", scenario,
                                     space.name))
    if not jobs:
        return
    results = _evaluate(executor, [j for js in jobs.values() for j in js], cached, journal, bar)
    cached.update(results)
    for name, js in jobs.items():
        studies[name].tell(number, objective([results[k] for k, _, _ in js], spec.objective))


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="tune", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, smoothing=0.1)


def _results(spec: TuneSpec, spaces: list[Space], studies: dict, n_trials: int,
             cached: dict) -> dict[str, StudyResult]:
    out = {}
    for space in spaces:
        trials = []
        for t in studies[space.name].get_trials(deepcopy=False)[:n_trials]:
            settings = t.user_attrs["settings"]
            keys = [f"{member_key(apply_settings(m.scenario, space, settings))}.{space.name}"
                    for m in spec.design.members]
            metrics = [cached[k] for k in keys]
            trials.append({"number": t.number, "value": t.value, "settings": settings,
                           "members": metrics,
                           "member_objectives": [member_objective(m, spec.objective)
                                                 for m in metrics]})
        best = min(trials, key=lambda r: (r["value"], r["number"]))
        out[space.name] = StudyResult(space=space, trials=trials, best=best)
    return out


def run_tune(spec: TuneSpec, out_dir: Path, *, trials: int | None = None,
             executor: str = "local", workers: int | None = None, address: str | None = None,
             progress: bool = True) -> dict[str, StudyResult]:
    """Tune every estimator of ``spec`` (resuming ``out_dir``), and return the studies.

    Parameters
    ----------
    spec : TuneSpec
        From :func:`testbed.tune.load_tune`.
    out_dir : Path
        ``journal.log`` and ``rows.jsonl`` are written there as trials finish.
    trials : int, optional
        Trials per estimator (default: the tune file's).
    executor, workers, address
        See :func:`testbed.sweep.executors.open_executor`.
    progress : bool
        A progress bar on stderr (member runs).

    Raises
    ------
    TuneError
        ``trials`` below 1, or ``out_dir`` holds another tune (nothing written).
    """
    n_trials = spec.trials if trials is None else trials
    if n_trials < 1:
        raise TuneError(f"--trials: needs at least 1, got {n_trials}")
    check_executor(executor, workers, address)
    check_out_dir(out_dir)
    spaces = spec.spaces()
    if (out_dir / STUDY_JOURNAL).is_file():
        _studies(spec, spaces, out_dir)  # the fingerprint checked before anything is written
    with ExitStack() as stack:
        ex = stack.enter_context(open_executor(executor, workers, address))
        out_dir.mkdir(parents=True, exist_ok=True)
        studies = _studies(spec, spaces, out_dir)
        cached = read_journal(out_dir)
        journal = stack.enter_context(open_journal(out_dir))
        total = n_trials * len(spaces) * len(spec.design.members)
        bar = stack.enter_context(_progress_bar(total, progress))
        for number in range(n_trials):
            _round(spec, spaces, studies, number, ex, cached, journal, bar)
    return _results(spec, spaces, studies, n_trials, {**read_journal(out_dir), **cached})
