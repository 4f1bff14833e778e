"""A small TOML writer for the files the testbed writes (calibrated thresholds, tuned settings).

The standard library reads TOML (``tomllib``) but does not write it; the files
need only nested tables of numbers, strings, booleans and lists of them, written here so
that ``tomllib.loads(dumps(d)) == d`` (a test checks the round trip); a ``None`` value (TOML
has no null) is left out.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

__all__ = ["dumps", "write_atomic"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML output: non-finite number {v}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }" \
            if v else "{}"
    raise TypeError(f"TOML output: cannot write a {type(v).__name__}")


def _table(lines: list[str], prefix: str, table: dict) -> None:
    table = {k: v for k, v in table.items() if v is not None}  # TOML has no null: left out
    scalars = {k: v for k, v in table.items() if not (isinstance(v, dict) and v)}
    tables = {k: v for k, v in table.items() if isinstance(v, dict) and v}
    if prefix and (scalars or not tables):
        lines.append(f"[{prefix}]")
    for k, v in scalars.items():
        lines.append(f"{_key(k)} = {_value(v)}")
    if scalars and prefix:
        lines.append("")
    for k, v in tables.items():
        _table(lines, f"{prefix}.{_key(k)}" if prefix else _key(k), v)


def dumps(data: dict, header: str = "") -> str:
    """TOML text of ``data``; ``header`` lines are written first as comments."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    _table(lines, "", data)
    return "\n".join(lines).rstrip() + "\n"


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
