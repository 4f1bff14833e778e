"""The plant against the observer's model (issue 7, section 1): parameters side by side.

Pure: a function of the typed :class:`~testbed.run.summary.RunSummary`.
``plant.parameters`` is what MuJoCo simulates (read back from the compiled, perturbed
plant), ``model.parameters`` what the observer was designed on, and ``model.mismatch``
the relative difference ``(plant - model) / |model|`` per parameter.  Effects the T-S
model does not have (``plant.unmodelled``: friction, extra damping, a control range) and
the delays of ``plant.perturb`` are listed beside them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from testbed.report.text import fmt, missing
from testbed.run.summary import RunSummary, mismatched_parameters, plant_effects

__all__ = ["PlantModelFinding", "plant_model_finding"]

@dataclass(frozen=True)
class PlantModelFinding:
    """Plant against model for one run.

    Attributes
    ----------
    status : {"same", "differ", "absent"}
        ``absent``: ``summary.json`` has no ``model`` section (an older run).
    text : str
        One sentence.
    rows : list of [parameter, plant, model, mismatch]
        Every parameter, the differing ones first (empty when absent).
    effects : dict
        The unmodelled effects and delays the plant has (non-zero ones only).
    """

    status: str
    text: str
    rows: list[list[str]]
    effects: dict[str, Any]


def _mismatch_text(value: float | None, plant: float | None) -> str:
    if value is None:
        return "model 0, plant " + fmt(plant)
    if missing(value):
        return "n/a"
    return f"{100.0 * value:+.2f} %"


def plant_model_finding(summary: RunSummary) -> PlantModelFinding:
    """Compare ``plant.parameters`` with ``model.parameters`` (see the module docstring)."""
    model = summary.model
    if model is None:
        return PlantModelFinding(
            "absent", "summary.json has no model section (an older run): what the observer "
                      "was designed on is not recorded", [], {})
    plant = summary.plant.parameters
    names = list(dict.fromkeys([*model.parameters, *plant]))
    differing = mismatched_parameters(model)
    differ = [n for n in names if n in differing]

    def mismatch(n: str) -> str:
        return _mismatch_text(model.mismatch[n], plant.get(n)) if n in model.mismatch else "n/a"

    rows = [[n, fmt(plant.get(n), ".6g"), fmt(model.parameters.get(n), ".6g"), mismatch(n)]
            for n in [*differ, *(n for n in names if n not in differ)]]
    effects = plant_effects(summary.plant)
    if not differ and not effects:
        text = (f"plant = model: the observer's model has the plant's {len(names)} "
                "parameters and the plant has no unmodelled effect")
        return PlantModelFinding("same", text, rows, effects)
    parts = [f"{n} {mismatch(n)}" for n in differ]
    parts += [f"{k} = {v}" for k, v in effects.items()]
    text = "plant ≠ model: " + ", ".join(parts)
    return PlantModelFinding("differ", text, rows, effects)
