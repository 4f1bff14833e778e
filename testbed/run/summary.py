"""The run summary (``summary.json``) as typed dataclasses, defined in one place.

:class:`RunSummary` is what the runner builds at the end of a run, what ``testbed run``
prints and writes, and what ``testbed report`` reads back. Every section is a small
dataclass; the field order is the key order of the JSON file (the codec is
:mod:`testbed.typed_json`).

* :meth:`RunSummary.to_dict` gives the JSON object (plain ``dict``/``list``/``float``/
  ``str``/``None``), key for key and in the order ``summary.json`` has always had.
* :meth:`RunSummary.from_dict` checks every field's type and raises
  :class:`~testbed.errors.BadInputError` naming the file and the field
  (``runs/paper/summary.json: faults[3].settle_time_s: expected a number or null, got
  a string``) for a missing field, a field of the wrong type, or a field it does not know.
  ``from_dict(d).to_dict() == d`` for every valid ``d``.

Adding a section
----------------
Write a dataclass for it, add it to the parent with a default of ``None`` and the
metadata :data:`~testbed.typed_json.OPTIONAL` (``field(default=None, metadata=OPTIONAL)``):
it is then absent from the JSON when ``None``, so older summaries still load and today's
keys are unchanged. Awkward keys are mapped with ``metadata={"key": "pass"}``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from testbed.control.summary import ControlSummary
from testbed.errors import BadInputError
from testbed.run.summary_detection import DetectionSettings, DetectionSummary
from testbed.scenario.faults import FAULT_KINDS
from testbed.typed_json import OPTIONAL, JsonSection

__all__ = [
    "MISMATCH_ATOL",
    "CertificateSummary",
    "EstimatorEvent",
    "EstimatorSummary",
    "FaultChange",
    "FaultEvent",
    "ModelSummary",
    "ObserverSettings",
    "PlantSummary",
    "RunSummary",
    "SignalMetrics",
    "SynthesisSummary",
    "Timing",
    "load_summary",
    "mismatched_parameters",
    "plant_effects",
    "plant_matches_model",
    "sector_text",
]


# --------------------------------------------------------------------------- sections


@dataclass
class SynthesisSummary(JsonSection):
    """One LMI synthesis (:class:`observer.SynthesisResult` without the Lyapunov matrices).

    ``gains[j]`` is ``W_j`` (eq. 33), rows named by ``gain_rows`` (the augmented state
    ``X1``), columns by ``gain_columns`` (the outputs).
    """

    method: str
    beta: float
    margin: float
    relaxation: str
    feasible: bool
    status: str
    solver: str
    reason: str | None
    gains: list[list[list[float]]] | None
    achieved_decay: float | None
    psi_radii: list[list[float]] | None
    max_block_eigenvalue: float | None
    worst_block: list[int] | None
    condition_number: float | None
    kappa: float | None
    ultimate_bound_gain: float | None
    lipschitz_constant: float | None
    n_blocks: int
    block_size: int
    n_variables: int
    build_time_s: float  # wall clock (not deterministic), as the two below and Timing
    compile_time_s: float
    solve_time_s: float
    findings: list[str]
    gain_rows: list[str]
    gain_columns: list[str]

    @classmethod
    def from_result(cls, result: Any, rows: list[str], columns: list[str]) -> SynthesisSummary:
        """From a :class:`observer.SynthesisResult` and the gains' row and column names."""
        data = {k: v for k, v in result.to_dict().items() if k != "lyapunov"}
        data["gain_rows"] = list(rows)
        data["gain_columns"] = list(columns)
        return cls.from_dict(data, source="SynthesisResult")


@dataclass
class FaultChange(JsonSection):
    """One fault change (an onset or an end) and its settling: the fields every event of
    the summary shares, in this order (:class:`FaultEvent`, :class:`EstimatorEvent`).

    ``onset_s`` is the time of the *event*: the window's end for ``event == "end"`` (the
    JSON key keeps its historical name; :attr:`time_s` says what it is).
    """

    name: str
    kind: Literal[FAULT_KINDS]
    event: Literal["onset", "end"]
    onset_s: float
    magnitude: float
    band: float
    settle_time_s: float | None

    @property
    def time_s(self) -> float:
        """When the event happens: the fault's onset or its end."""
        return self.onset_s

    @property
    def settled(self) -> bool:
        """True when the estimate entered the band and stayed there."""
        return self.settle_time_s is not None and math.isfinite(self.settle_time_s)


@dataclass
class FaultEvent(FaultChange):
    """The settling of one fault event of the T-S observer against its bound (see
    :mod:`testbed.run.metrics`)."""

    settle_bound_s: float | None
    passed: bool = field(metadata={"key": "pass"})


@dataclass
class SignalMetrics(JsonSection):
    """Error of one state or fault estimate over the run (see :mod:`testbed.run.metrics`)."""

    rmse: float
    max_abs_error_after_settling: float | None
    mean_error_after_settling: float | None = field(metadata=OPTIONAL)
    bound: float | None
    passed: bool = field(metadata={"key": "pass"})


@dataclass
class PlantSummary(JsonSection):
    """The MuJoCo plant: model file, integrator, timestep, the parameters read from it.

    ``parameters`` are read back from the compiled plant *after* its perturbation (what
    MuJoCo simulates); ``unmodelled`` lists the effects it has that the T-S model has not
    (friction, extra damping, a control range); ``perturb`` is the scenario's
    ``[plant.perturb]`` table, including the delays.
    """

    mjcf: str
    integrator: str
    timestep_s: float
    parameters: dict[str, float]
    unmodelled: dict[str, Any] | None = field(default=None, metadata=OPTIONAL)
    perturb: dict[str, Any] | None = field(default=None, metadata=OPTIONAL)


@dataclass
class ModelSummary(JsonSection):
    """The observer's nominal model: the MJCF it was derived from and its parameters.

    ``mismatch`` is ``(plant - model) / |model|`` per parameter (None where the model's
    value is zero and the plant's is not).  ``sector_rad``: the sector ``|thl| <= R`` of a
    narrow ``[model] sector_rad`` (left out for the default ``pi``); the summary's
    ``sector_ok`` and every certificate of the rules cover ``|thl| <= R`` only.
    """

    mjcf: str
    discretisation: str
    parameters: dict[str, float]
    mismatch: dict[str, float | None]
    sector_rad: float | None = field(default=None, metadata=OPTIONAL)


def sector_text(summary: RunSummary, pi: str = "pi") -> str:
    """The bound ``R`` of the run's sector ``|thl| <= R`` as text: ``pi`` (also for a
    summary without a ``model`` section) or ``"0.3 rad"``."""
    model = summary.model
    return pi if model is None or model.sector_rad is None else f"{model.sector_rad:g} rad"


#: A relative mismatch below this is zero: both sides read the same MJCF numbers, and the
#: only differences then are roundings of a scale factor of 1 (about 1e-16).
MISMATCH_ATOL = 1e-12
#: The delays of ``[plant.perturb]`` (whole samples), unmodelled like friction.
PLANT_DELAYS = ("measurement_delay_samples", "input_delay_samples")


def mismatched_parameters(model: ModelSummary) -> dict[str, float | None]:
    """The parameters whose plant value differs from the model's: ``name -> mismatch``
    (None: the model's value is 0 and the plant's is not)."""
    return {k: v for k, v in model.mismatch.items() if v is None or abs(v) > MISMATCH_ATOL}


def plant_effects(plant: PlantSummary) -> dict[str, Any]:
    """What the plant has and the T-S model has not: non-zero unmodelled effects, delays."""
    effects = {k: v for k, v in (plant.unmodelled or {}).items() if v not in (0, 0.0, None)}
    return effects | {k: v for k, v in (plant.perturb or {}).items() if k in PLANT_DELAYS and v}


def plant_matches_model(plant: PlantSummary, model: ModelSummary) -> bool:
    """No parameter differs and no unmodelled effect or delay: the plant is the model's."""
    return not mismatched_parameters(model) and not plant_effects(plant)


@dataclass
class ObserverSettings(JsonSection):
    """The scenario's ``[observer]`` table as the run used it."""

    method: str
    beta: float
    region_rad: float | None = field(metadata=OPTIONAL)
    link_angle_bound_rad: float
    relaxation: str
    margin: float
    discretisation: str
    premise: str
    initial_estimate: list[float] | None
    #: Method "robust": the parameter box (factor ranges); absent when not given.
    robust_scale: dict[str, list[float]] | None = field(default=None, metadata=OPTIONAL)
    #: The gains file (``observer.gains``); absent when the gains were synthesised.
    gains: str | None = field(default=None, metadata=OPTIONAL)
    #: Methods "separation", "kalman_gains": their table; absent for the other methods.
    separation: dict[str, Any] | None = field(default=None, metadata=OPTIONAL)
    kalman_gains: dict[str, Any] | None = field(default=None, metadata=OPTIONAL)


@dataclass
class EstimatorEvent(FaultChange):
    """One fault change as one estimator saw it (see ``testbed.run.metrics.estimator_metrics``).

    ``peak_error[c]`` is ``max |fh_c - f_c|`` over the transient window after the event,
    for *every* fault channel ``c``: the changed one, and the others (cross-coupling).
    """

    peak_error: dict[str, float | None]


@dataclass
class EstimatorSummary(JsonSection):
    """The metrics of one estimator (the T-S observer or a baseline), the same for all.

    ``detection``: the alarms of ``[detection]`` scored (absent without it);
    ``convergence``: time to converge from the initial estimate, per fault channel
    (``per_fault``) and overall (``all``); ``signals``: per state and fault, ``rmse``
    and ``max_abs_error_after_settling``; ``cost_per_sample_us``: measured in the run (wall
    clock, not deterministic: see :class:`Timing`); ``settings``: the settings it ran with
    (the filters: every noise setting; a user's estimator: those the scenario gave),
    ``settings_source``: where its defaults came from (``"rule"`` or a tuned settings
    file, ``+ given`` with scenario settings); ``loop``: ``"compiled"`` or ``"numpy"``
    (:mod:`testbed.estimators.compiled`; absent when it does not say)."""

    events: list[EstimatorEvent]
    peak_transient_error: dict[str, float | None]
    slowest_settle_s: float | None
    convergence: dict[str, Any]
    signals: dict[str, dict[str, float | None]]
    cost_per_sample_us: float | None
    settings: dict[str, Any] | None = field(default=None, metadata=OPTIONAL)
    settings_source: str | None = field(default=None, metadata=OPTIONAL)
    loop: str | None = field(default=None, metadata=OPTIONAL)
    detection: DetectionSummary | None = field(default=None, metadata=OPTIONAL)


@dataclass
class CertificateSummary(JsonSection):
    """What is proven for this run's gains with the premise NOT measured (docs/method.md section 9).

    The mean-value (DMVT) certificate: one quadratic Lyapunov function decaying at rate
    ``decay`` while ``|thl|, |thl_hat| <= region_rad``. ``certified`` is False (with a
    ``reason``) when no decay < 1 is proven there. ``left_region_at_s``: the first sample
    after ``after_s`` (the initial transient) where the plant or the estimate was outside
    the region (None: the whole run is covered by the proof, if ``certified``).
    """

    kind: str
    region_rad: float
    certified: bool
    decay: float | None
    reason: str | None
    after_s: float
    left_region_at_s: float | None
    #: The proof is about the observer's own T-S model; False when the plant is known to
    #: differ from it (perturbed parameters, unmodelled effects, delays). Even when True,
    #: the MuJoCo plant is not the Euler model: the gap is a disturbance the proof does not
    #: bound.
    plant_matches_model: bool | None = field(default=None, metadata=OPTIONAL)


@dataclass
class Timing(JsonSection):
    """Wall-clock seconds: ``wall_s`` from the run's start (the physics' start when the
    caller started it first, as ``testbed run`` does) to the summary, ``simulate_s`` the
    physics and sensors, ``synthesis_s`` from ``run_scenario``'s call to the gains.

    Measured, so not deterministic. They are not the only measured fields of the summary:
    every synthesis section's ``build_time_s``, ``compile_time_s`` and ``solve_time_s``
    (``synthesis`` and ``paper_theorem``) and each estimator's ``cost_per_sample_us`` are
    wall-clock too. Everything else is a function of the scenario and the code: the same
    scenario and seed give it bit for bit.
    """

    wall_s: float
    simulate_s: float
    synthesis_s: float


@dataclass
class RunSummary(JsonSection):
    """Everything ``summary.json`` holds about one run.

    Attributes
    ----------
    passed : bool
        The run's verdict (JSON key ``pass``).
    paper_theorem : SynthesisSummary or None
        Theorem (31) of the paper solved for this model; absent from the JSON when None.
    certified_region_ok : bool or None
        Method ``lipschitz`` only: the link angle stayed in the certificate's region.
    max_premise_mismatch : float or None
        ``max |mu_true - mu_est|``; None without an observer.
    failure : str or None
        Why the run failed before its bounds were checked; absent when None.
    recording : str or None
        The ``.rrd`` written beside the summary (added by ``testbed run``); absent when None.
    """

    scenario: str
    scenario_file: str
    description: str
    expect: Literal["pass", "fail"]
    passed: bool = field(metadata={"key": "pass"})
    seed: int
    synthesis: SynthesisSummary
    paper_theorem: SynthesisSummary | None = field(metadata=OPTIONAL)
    faults: list[FaultEvent]
    signals: dict[str, SignalMetrics]
    sector_ok: bool
    max_abs_link_angle: float
    certified_region_ok: bool | None
    max_premise_mismatch: float | None
    mujoco_warnings: list[str]
    plant: PlantSummary
    model: ModelSummary | None = field(metadata=OPTIONAL)
    observer: ObserverSettings
    samples: int
    sample_time_s: float
    estimators: dict[str, EstimatorSummary] | None = field(metadata=OPTIONAL)
    certificate: CertificateSummary | None = field(metadata=OPTIONAL)
    #: The estimator the bounds judged (``faults``, ``signals``, ``pass``) when not the
    #: T-S observer (``bounds.judge``); absent for the T-S observer.
    judged_by: str | None = field(metadata=OPTIONAL)
    timing: Timing
    #: ``[control]``: the closed loops' tracking and effort (testbed.control.summary).
    control: ControlSummary | None = field(default=None, metadata=OPTIONAL)
    failure: str | None = field(default=None, metadata=OPTIONAL)
    #: Baselines that broke during the run (raised, wrong shape, no finite value): name ->
    #: one line; they have no ``estimators`` entry and the run fails. Absent when none.
    estimator_failures: dict[str, str] | None = field(default=None, metadata=OPTIONAL)
    recording: str | None = field(default=None, metadata=OPTIONAL)
    #: The scenario's ``[detection]`` as run and its verdict (absent without it).
    detection: DetectionSettings | None = field(default=None, metadata=OPTIONAL)

    def to_json(self) -> str:
        """The text of ``summary.json`` (two-space indent, trailing newline)."""
        return json.dumps(self.to_dict(), indent=2) + "\n"


def load_summary(path: str | Path) -> RunSummary:
    """Read and check a ``summary.json``.

    Raises
    ------
    BadInputError
        The file cannot be read, is not JSON, or a field is missing, mistyped or unknown;
        one line naming the file (and the field).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise BadInputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadInputError(f"{path}: not valid JSON: {' '.join(str(exc).split())}") from None
    return RunSummary.from_dict(data, source=path)
