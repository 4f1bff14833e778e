"""Pass/fail metrics of a run, defined in one place.

Definitions
-----------
event
    The onset or the end of a fault window, on any channel.
band
    ``max(band_rel * |step|, band_abs)`` where ``step`` is the window's magnitude
    (step or ramp faults) and 0 for a stuck sensor (so only ``band_abs`` applies).
settle time (of an event on channel c; ramp onsets have none: a ramp starts from 0)
    The first time after the event from which ``|fh_c - f_c|`` stays within the band until
    the next event on any channel (or the end of the run).  ``None`` when the error is
    still outside the band at the last sample before that next event: it never settled.
transient
    ``transient_s`` seconds after ``t = 0`` and after every event.
error after settling (of a state or a fault)
    ``max |estimate - true|`` over the samples outside every transient.
rmse
    Root mean square of the error over the whole run.
"""

from __future__ import annotations

import numpy as np

from testbed.record import RunRecord
from testbed.scenario import BoundsConfig

__all__ = ["evaluate", "event_times", "settle_time", "transient_mask"]


def event_times(record: RunRecord) -> np.ndarray:
    """Sorted onsets and ends of all windows that fall inside the run."""
    horizon = record.t[-1]
    times = {w.onset_s for w in record.windows} | {w.end_s for w in record.windows}
    return np.array(sorted(x for x in times if x <= horizon))


def settle_time(t: np.ndarray, err: np.ndarray, band: float, t_event: float,
                t_next: float) -> float | None:
    """Settle time of ``err`` after ``t_event`` within ``band``, up to ``t_next``.

    See the module docstring; returns ``None`` when it never settles.
    """
    seg = np.flatnonzero((t >= t_event - 1e-12) & (t < t_next - 1e-12))
    if seg.size == 0:
        return None
    outside = ~(np.abs(err[seg]) <= band)  # NaN counts as outside
    if not outside.any():
        return 0.0
    last = np.flatnonzero(outside)[-1]
    if last == seg.size - 1:
        return None
    return float(t[seg[last + 1]] - t_event)


def transient_mask(t: np.ndarray, events: np.ndarray, transient_s: float) -> np.ndarray:
    """True on samples inside a transient (after t = 0 or after any event)."""
    mask = t < t[0] + transient_s
    for e in events:
        mask |= (t >= e - 1e-12) & (t < e + transient_s)
    return mask


def _rmse(err: np.ndarray) -> float:
    return float(np.sqrt(np.mean(err**2)))


def evaluate(record: RunRecord, bounds: BoundsConfig) -> dict:
    """Fault settle times and signal errors against the bounds.

    Returns
    -------
    dict with keys ``faults`` (one entry per event: name, event, onset_s, magnitude,
    band, settle_time_s, settle_bound_s, pass), ``signals`` (per state and fault: rmse,
    max_abs_error_after_settling, bound, pass) and ``pass``.
    """
    t = record.t
    events = event_times(record)
    horizon_end = t[-1] + (t[1] - t[0])
    faults = []
    for w in record.windows:
        c = record.fault_names.index(w.name)
        err = record.f_est[:, c] - record.f_true[:, c]
        step = 0.0 if w.kind == "stuck" else abs(w.magnitude)
        band = max(bounds.band_rel * step, bounds.band_abs)
        # A ramp starts from zero: its onset is no step, so there is nothing to settle
        # (its tracking shows in the error after settling); its end is a step.
        kinds = [] if w.kind == "ramp" else [("onset", w.onset_s)]
        if bounds.check_fault_ends and w.end_s <= t[-1]:
            kinds.append(("end", w.end_s))
        for kind, te in kinds:
            later = events[events > te + 1e-12]
            t_next = float(later[0]) if later.size else float(horizon_end)
            st = settle_time(t, err, band, te, t_next) if band > 0 else None
            bound = bounds.settle_time_s
            ok = bound is None or (st is not None and st <= bound + 1e-9)
            faults.append({
                "name": w.name,
                "kind": w.kind,
                "event": kind,
                "onset_s": te,
                "magnitude": w.magnitude,
                "band": band,
                "settle_time_s": st,
                "settle_bound_s": bound,
                "pass": bool(ok),
            })
    mask = transient_mask(t, events, bounds.transient_s)
    signals = {}
    pairs = [(n, record.z_est[:, i] - record.z_true[:, i], bounds.state_error.get(n))
             for i, n in enumerate(record.state_names)]
    pairs += [(n, record.f_est[:, i] - record.f_true[:, i], bounds.fault_error.get(n))
              for i, n in enumerate(record.fault_names)]
    for name, err, bound in pairs:
        settled = err[~mask]
        max_after = float(np.max(np.abs(settled))) if settled.size else None
        ok = bound is None or (max_after is not None and max_after <= bound)
        signals[name] = {
            "rmse": _rmse(err),
            "max_abs_error_after_settling": max_after,
            "bound": bound,
            "pass": bool(ok),
        }
    passed = all(f["pass"] for f in faults) and all(s["pass"] for s in signals.values())
    return {"faults": faults, "signals": signals, "pass": bool(passed)}
