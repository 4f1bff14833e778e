"""The reproduction report: the paper's figures re-drawn from runs, and its claims checked.

:func:`write_report` reads run directories written by the runner (``summary.json`` and
``record.npz``), draws PNG analogues of the seed paper's figures next to ``report.md``
(Fig. 1 actuator fault, Fig. 2 sensor fault, Figs. 3-8 the six states, each with its
estimate), a zoom on every fault event against its settling band, an overlay of every
estimator (the T-S observer, the EKF, the Kalman filter) per fault, and one overview
figure ``main.png`` for the README. ``report.md`` then sets each claim of the paper
beside what the runs measured, and per run compares the estimators, states the gains'
certificate and whether the run stayed inside its region, and sets the plant's
parameters beside the observer's model's when they differ.

Every number shown comes from ``summary.json`` (metrics, synthesis) or from the
:class:`~testbed.run.record.RunRecord` (curves, weight mismatch); a missing value is written
``n/a`` rather than guessed.

Modules: :mod:`~testbed.report.runs` loads and checks the inputs,
:mod:`~testbed.report.claims` turns typed summaries into verdicts (pure),
:mod:`~testbed.report.estimators`, :mod:`~testbed.report.certificate` and
:mod:`~testbed.report.mismatch` judge the estimators, the certificate and the plant
against the model (pure), :mod:`~testbed.report.sections` writes those sections (pure),
:mod:`~testbed.report.figures` draws (matplotlib), :mod:`~testbed.report.markdown` writes
the text (pure), :mod:`~testbed.report.text` formats numbers and tables.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from testbed.errors import BadInputError

if TYPE_CHECKING:  # at run time: __getattr__
    from testbed.report.claims import CLAIMED_SETTLE_S, SETTLE_BAND

__all__ = ["CLAIMED_SETTLE_S", "SETTLE_BAND", "write_report"]


def write_report(run_dirs: list[Path], out_dir: Path | None = None) -> Path:
    """Write ``report.md`` and its PNG figures for one or more runs.

    Parameters
    ----------
    run_dirs : list of Path
        Run directories, each holding ``summary.json`` and ``record.npz`` (as written by
        the runner); typically one per synthesis method on the same scenario.
    out_dir : Path, optional
        Where ``report.md`` and the figures go (created); default the first run directory.

    Returns
    -------
    Path
        The path of ``report.md``.

    Raises
    ------
    BadInputError
        If no run directory is given, or one does not exist, lacks ``summary.json`` or
        ``record.npz``, or holds a malformed one (the message names the file and field).
        Every input is checked before anything is created or written.

    Notes
    -----
    Figures per run, prefixed with the run directory's name: ``fig1``/``fig2`` the
    faults (actuator, sensor), ``fig3``-``fig8`` the states, each against its estimate
    with the fault windows shaded (the analogues of the paper's Figs. 1-8), and
    ``zoomNN`` one per fault event listed in ``summary.json``, and ``estimators_<fault>``
    (every estimator overlaid, with a settling and a cross-coupling zoom) when the record
    holds baseline estimates, and ``controlNN`` one per fault window of a ``[control]``
    run (every closed loop's tracking error and voltage, with and without accommodation:
    :mod:`testbed.report.control`). ``main.png`` overlays the fault estimates and errors
    of the runs with the first run's fault windows
    (:func:`~testbed.report.runs.overview_runs`). The claims are those of
    :mod:`testbed.report.claims`; the estimators, certificate, plant-vs-model and control
    sections those of :mod:`testbed.report.sections`.
    """
    from testbed.report.claims import claim_rows  # the writer's modules: not the recording's
    from testbed.report.control import control_figures
    from testbed.report.detection_figures import detection_figures
    from testbed.report.estimator_figures import estimator_figures
    from testbed.report.figures import main_figure, run_figures
    from testbed.report.markdown import report_markdown
    from testbed.report.runs import load_runs, overview_runs

    runs = load_runs([Path(d) for d in run_dirs])
    out = Path(out_dir) if out_dir is not None else runs[0].directory
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInputError(f"{out}: cannot create the report folder: "
                            f"{exc.strerror or exc}") from None
    for run in runs:
        run.figures = (estimator_figures(run, out) + detection_figures(run, out)
                       + run_figures(run, out) + control_figures(run, out))
    main_figure(overview_runs(runs), out / "main.png")
    report = out / "report.md"
    report.write_text(report_markdown(runs, claim_rows([r.evidence() for r in runs]), out))
    return report


def __getattr__(name: str):
    """The paper's claimed settling time and band, from :mod:`testbed.report.claims` on
    first use: ``testbed run``'s recording imports :mod:`testbed.report.sections` only."""
    if name in ("CLAIMED_SETTLE_S", "SETTLE_BAND"):
        from testbed.report import claims

        return getattr(claims, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
