"""Text formatting shared by the claims and the markdown: numbers, verdicts, tables, labels.

Pure functions of their arguments (no file, no matplotlib).
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from testbed.run.summary import SynthesisSummary

__all__ = [
    "cell",
    "fault_kind",
    "fmt",
    "method_text",
    "missing",
    "pretty",
    "run_tag",
    "slug",
    "table",
    "unit_text",
    "verdict",
]


def missing(value: Any) -> bool:
    """True for None and for a float that is not finite (NaN, inf)."""
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def fmt(value: Any, spec: str = ".3g", unit: str = "") -> str:
    """Format a number (or text) for a table; ``n/a`` when absent or not finite."""
    if missing(value):
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float, np.integer, np.floating)):
        text = format(float(value), spec)
        return f"{text} {unit}".rstrip()
    return str(value)


def verdict(value: bool | None) -> str:
    """``PASS``, ``FAIL`` or ``n/a``."""
    if missing(value):
        return "n/a"
    return "PASS" if bool(value) else "FAIL"


def cell(text: Any) -> str:
    """One markdown table cell: pipes escaped, on one line."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A markdown table as lines, followed by an empty line."""
    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return lines + [""]


def pretty(name: str) -> str:
    """``motor_angle`` -> ``motor angle``."""
    return name.replace("_", " ")


def slug(text: str) -> str:
    """A file-name-safe version of ``text``."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_") or "run"


def unit_text(units: tuple[str, ...], i: int) -> str:
    """Unit ``i`` for display (``rad/s^2`` shown as ``rad/s²``), empty when absent."""
    unit = units[i] if i < len(units) and units[i] else ""
    return unit.replace("^2", "²")


def fault_kind(channel: str | None) -> str:
    """``"actuator fault"``, ``"sensor fault"``, or ``"fault"`` when the channel is unknown."""
    return f"{channel} fault" if channel in ("actuator", "sensor") else "fault"


def method_text(synthesis: SynthesisSummary) -> str:
    """``"<method>, β = <beta>"``."""
    text = fmt(synthesis.method)
    if not missing(synthesis.beta):
        text += f", β = {fmt(synthesis.beta)}"
    return text


def run_tag(label: str, synthesis: SynthesisSummary) -> str:
    """``"<label> (<method>, β = <beta>)"``, without repeating a label equal to the method."""
    method = method_text(synthesis)
    if label == synthesis.method:
        return method
    return f"{label} ({method})"
