"""The metadata document of a recording (entity ``meta``): the run's meta, labels, windows.

The run's summary is shown by the report's own sections, given by the caller
(:func:`testbed.report.sections.summary_lines`; the recording does not import the
report, which sits above it).
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from testbed.recording.styles import estimator_styles
from testbed.run.record import RunRecord

__all__: list[str] = []


def _fmt_meta(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (dict, list, tuple)):
        return "`" + json.dumps(value) + "`"
    return str(value)


def _meta_markdown(record: RunRecord, sections: Sequence[str] = ()) -> str:
    """Markdown of ``record.meta``, the labels, the fault windows, the estimators, then
    ``sections`` (markdown lines: the report's sections on the run's summary), then the
    long ``meta`` entries (e.g. the gains) as JSON blocks."""
    meta = record.meta
    title = meta.get("scenario") or "run"
    lines = [f"# {title}", ""]
    big = {k: v for k, v in meta.items()
           if isinstance(v, (dict, list)) and len(json.dumps(v)) > 80}
    lines += ["| key | value |", "| --- | --- |"]
    for key, value in meta.items():
        if key not in big:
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
    lines += list(sections)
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
