"""The metadata document of a recording (entity ``meta``): markdown tables from the summary.

Given the run's summary, it tabulates the plant's parameters against the model's with
their mismatch, and every estimator's metrics.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from testbed.recording.styles import ESTIMATOR_LABELS, estimator_styles
from testbed.run.record import RunRecord

__all__ = [
]


def _fmt_meta(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (dict, list, tuple)):
        return "`" + json.dumps(value) + "`"
    return str(value)


_SUMMARY_SECTIONS = ("plant", "model", "estimators")
"""The ``summary.json`` sections the metadata document tabulates."""


def _meta_markdown(record: RunRecord, summary: Mapping[str, Any] | None = None) -> str:
    """Markdown summary of ``record.meta``, the labels, the fault windows, the estimators
    and, when ``summary`` (or the meta) holds them, the plant's parameters against the
    model's and every estimator's metrics."""
    meta = {**record.meta, **{k: summary[k] for k in _SUMMARY_SECTIONS
                              if summary and summary.get(k) is not None}}
    title = meta.get("scenario") or "run"
    lines = [f"# {title}", ""]
    scored = ("estimators",) if _is_estimators_section(meta.get("estimators")) else ()
    tabled = _plant_vs_model_keys(meta) + scored
    big = {k: v for k, v in meta.items() if isinstance(v, (dict, list)) and len(json.dumps(v)) > 80
           and k not in tabled}
    lines += ["| key | value |", "| --- | --- |"]
    for key, value in meta.items():
        if key not in big and key not in tabled:
            lines.append(f"| {key} | {_fmt_meta(value).replace('|', '/')} |")
    styles = estimator_styles(record)
    lines += [
        f"| samples | {record.n_samples} |",
        f"| states | {', '.join(record.state_names)} |",
        f"| faults | {', '.join(record.fault_names)} |",
        f"| outputs | {', '.join(record.output_names)} |",
        f"| estimators | {', '.join(label for label, _ in styles.values())} |",
        "",
    ]
    if record.windows:
        lines += [
            "## Fault windows",
            "",
            "| fault | kind | onset [s] | end [s] | magnitude |",
            "| --- | --- | --- | --- | --- |",
        ]
        lines += [
            f"| {w.name} | {w.kind} | {w.onset_s:g} | {w.end_s:g} | {w.magnitude:g} |"
            for w in record.windows
        ]
        lines.append("")
    if "plant" in tabled:
        lines += _plant_vs_model_markdown(meta["plant"], meta["model"])
    if scored:
        lines += _estimators_markdown(record, meta["estimators"])
    for key, value in big.items():
        lines += [f"## {key}", "", "```json", _compact_json(value), "```", ""]
    return "\n".join(lines)


def _compact_json(value: object, indent: str = "") -> str:
    """JSON with each list of scalars on one line (a gain matrix reads row by row)."""
    inner = indent + " "
    if isinstance(value, list) and value and any(isinstance(v, (list, dict)) for v in value):
        rows = ",\n".join(inner + _compact_json(v, inner) for v in value)
        return f"[\n{rows}\n{indent}]"
    if isinstance(value, dict) and value:
        rows = ",\n".join(f"{inner}{json.dumps(str(k))}: {_compact_json(v, inner)}"
                          for k, v in value.items())
        return f"{{\n{rows}\n{indent}}}"
    return json.dumps(value)


def _plant_vs_model_keys(meta: dict) -> tuple[str, ...]:
    """``("plant", "model")`` when both are summary sections with ``parameters``, else ()."""
    sections = [meta.get(key) for key in ("plant", "model")]
    if all(isinstance(sec, dict) and isinstance(sec.get("parameters"), dict)
           for sec in sections):
        return ("plant", "model")
    return ()


def _is_estimators_section(section: object) -> bool:
    """Whether ``section`` is the summary's ``estimators`` (name -> EstimatorSummary dict)."""
    return isinstance(section, dict) and bool(section) and all(
        isinstance(m, dict) and {"slowest_settle_s", "peak_transient_error", "signals"} <= set(m)
        for m in section.values())


def _fmt_metric(value: object) -> str:
    """A metric to 4 significant digits; ``-`` when absent (e.g. never settled)."""
    if value is None:
        return "-"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{float(value):.4g}"
    return str(value)


def _estimators_markdown(record: RunRecord, section: dict) -> list[str]:
    """Every estimator's headline metrics, one row each (the summary's ``estimators``).

    Per fault: the peak error after a fault change (any fault's), the largest error after
    settling and the RMSE; per estimator: the slowest settle, the time to converge from
    the initial estimate and the measured cost per sample.
    """
    units = dict(zip(record.fault_names, tuple(record.fault_units) + ("",) *
                     len(record.fault_names), strict=False))
    faults = record.fault_names

    def per_fault(title: str) -> list[str]:
        return [f"{title} {f} [{units[f]}]" if units[f] else f"{title} {f}" for f in faults]

    header = ["estimator", "slowest settle [s]", "converged after [s]",
              *per_fault("peak transient error"), *per_fault("max error after settling"),
              *per_fault("RMSE"), "cost per sample [µs]"]
    lines = ["## Estimators", "", "| " + " | ".join(header) + " |",
             "|" + " --- |" * len(header)]
    for name, m in section.items():
        signals = m.get("signals") or {}
        row = [ESTIMATOR_LABELS.get(name, name),
               _fmt_metric(m.get("slowest_settle_s")),
               _fmt_metric((m.get("convergence") or {}).get("all")),
               *[_fmt_metric(m["peak_transient_error"].get(f)) for f in faults],
               *[_fmt_metric((signals.get(f) or {}).get("max_abs_error_after_settling"))
                 for f in faults],
               *[_fmt_metric((signals.get(f) or {}).get("rmse")) for f in faults],
               _fmt_metric(m.get("cost_per_sample_us"))]
        lines.append("| " + " | ".join(row) + " |")
    lines.append("")
    return lines


def _fmt_mismatch(value: object) -> str:
    """A relative mismatch as a signed percentage, bold when non-zero."""
    if value is None:
        return "undefined (model 0)"
    if not isinstance(value, (int, float)):
        return str(value)
    if value == 0.0:
        return "0"
    return f"**{100.0 * value:+.3g} %**"


def _plant_vs_model_markdown(plant: dict, model: dict) -> list[str]:
    """The plant's parameters (what MuJoCo simulates) against the observer's model's.

    ``plant`` and ``model`` are the ``summary.json`` sections (``PlantSummary``,
    ``ModelSummary``): ``parameters`` each, ``mismatch`` in the model's, the effects the
    model lacks in ``plant["unmodelled"]`` and the scenario's ``[plant.perturb]`` in
    ``plant["perturb"]``.
    """
    plant_params, model_params = plant["parameters"], model["parameters"]
    mismatch = model.get("mismatch") or {}
    lines = ["## Plant vs model", "",
             f"plant: `{plant.get('mjcf', '?')}`, model: `{model.get('mjcf', '?')}`", "",
             "| parameter | plant (MuJoCo) | model (observer) | mismatch |",
             "| --- | --- | --- | --- |"]
    for key in dict.fromkeys([*model_params, *plant_params]):
        lines.append(f"| {key} | {_fmt_meta(plant_params.get(key, '-'))} | "
                     f"{_fmt_meta(model_params.get(key, '-'))} | "
                     f"{_fmt_mismatch(mismatch.get(key, '-'))} |")
    lines.append("")
    unmodelled = {k: v for k, v in (plant.get("unmodelled") or {}).items() if v}
    if unmodelled:
        lines += ["Unmodelled in the plant (the T-S model has none of these):", "",
                  "| effect | value |", "| --- | --- |"]
        lines += [f"| {k} | {_fmt_meta(v)} |" for k, v in unmodelled.items()]
        lines.append("")
    if plant.get("perturb"):
        lines += ["`[plant.perturb]`:", "", "```json", json.dumps(plant["perturb"], indent=1),
                  "```", ""]
    return lines
