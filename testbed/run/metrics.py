"""Pass/fail metrics of a run, defined in one place.

Definitions
-----------
event
    The onset or the end of a fault window, on any channel.
band
    ``max(band_rel * |step|, band_abs)`` where ``step`` is the window's magnitude
    (step, ramp or intermittent faults) and 0 for a stuck sensor, a gain fault or a noise
    burst (whose magnitude is no value of the fault; only ``band_abs`` applies).
settle time (of an event on channel c; ramp onsets have none: a ramp starts from 0, nor
    have noise-burst onsets: white noise cannot be followed)
    The first time after the event from which ``|fh_c - f_c|`` stays within the band until
    the next event on any channel (or the end of the run).  ``None`` when the error is
    still outside the band at the last sample before that next event: it never settled.
transient (the peak-error window)
    ``transient_s`` seconds after ``t = 0`` and after every event.
steady samples (the same for every estimator)
    The samples ``t_k`` with ``t_k - t_0 >= steady_after_s`` and ``t_k - e >= steady_after_s``
    for every event ``e <= t_k`` (``bounds.steady_after_s``, default 5 s): at a stated
    distance from the start and from every fault change on *any* channel.  They never
    depend on an estimator's own settle time, so a slow estimator's tail counts as its
    error unless it has died out ``steady_after_s`` after the change, and two estimators
    are scored on the same samples.
error after settling (of a state or a fault; ``S``: the steady samples)
    ``max_abs_error_after_settling = max_{k in S} |e_k|`` and
    ``mean_error_after_settling = (1/|S|) sum_{k in S} e_k`` (signed: the bias), with
    ``e_k = estimate_k - true_k``; ``None`` when ``S`` is empty (a scenario that bounds
    the error but leaves no steady sample is refused when it is loaded).
rmse
    Root mean square of the error over the whole run.
peak error (of an event, for every fault estimate; :func:`estimator_metrics`)
    ``max |fh_c - f_c|`` over ``[t_event, min(t_event + transient_s, t_next))`` for each
    channel ``c``, the changed one and the others (cross-coupling).  The estimate at
    ``t_event`` predicts that sample from earlier outputs, so the changed channel's peak
    is at least the step.
time to converge (from the initial estimate)
    The settle time from ``t = 0`` up to the first event, in the channel's band
    ``max(band_rel * largest |step| of its windows, band_abs)``; a channel with no band
    (no windows, ``band_abs = 0``) has none.
cost per sample
    Wall-clock time of the estimator over the record divided by the number of samples
    (measured by the caller; on a shared machine an upper figure).
"""

from __future__ import annotations

import numpy as np

from testbed.run.record import RunRecord
from testbed.scenario import BoundsConfig
from testbed.scenario.faults import ADDITIVE_KINDS

__all__ = [
    "estimator_metrics",
    "estimators_metrics",
    "evaluate",
    "event_times",
    "judge",
    "settle_time",
    "steady_mask",
    "transient_mask",
]


def event_times(record: RunRecord) -> np.ndarray:
    """Sorted onsets and ends of all windows that fall inside the run."""
    return _event_times(record.windows, record.t[-1])


def _event_times(windows, horizon: float) -> np.ndarray:
    times = {w.onset_s for w in windows} | {w.end_s for w in windows}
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


def steady_mask(t: np.ndarray, events: np.ndarray, steady_after_s: float) -> np.ndarray:
    """True on the steady samples: ``steady_after_s`` or more after ``t[0]`` and after every
    event at or before them (module docstring)."""
    return ~transient_mask(t, events, steady_after_s)


def _rmse(err: np.ndarray) -> float:
    return float(np.sqrt(np.mean(err**2)))


def _fault_events(t: np.ndarray, f_err: np.ndarray, windows, fault_names,
                  bounds: BoundsConfig):
    """Per event: ``(window, column, kind, t_event, t_next, band, settle_time)``."""
    events = _event_times(windows, t[-1])
    horizon_end = t[-1] + (t[1] - t[0])
    for w in windows:
        c = fault_names.index(w.name)
        err = f_err[:, c]
        step = abs(w.magnitude) if w.kind in ADDITIVE_KINDS else 0.0
        band = max(bounds.band_rel * step, bounds.band_abs_for(w.name))
        # A ramp starts from zero: its onset is no step, so there is nothing to settle
        # (its tracking shows in the error after settling); its end is a step. A noise
        # burst is white: nothing can settle on it, only its end is a step back to 0.
        kinds = [] if w.kind in ("ramp", "noise") else [("onset", w.onset_s)]
        if bounds.check_fault_ends and w.end_s <= t[-1]:
            kinds.append(("end", w.end_s))
        for kind, te in kinds:
            later = events[events > te + 1e-12]
            t_next = float(later[0]) if later.size else float(horizon_end)
            st = settle_time(t, err, band, te, t_next) if band > 0 else None
            yield w, c, kind, te, t_next, band, st


def _signal_errors(t: np.ndarray, errors, events: np.ndarray, bounds: BoundsConfig):
    """``name -> (rmse, max |error|, mean error)``, the last two over the steady samples
    (None when there is none); the mean is signed: the bias of the estimate."""
    steady = steady_mask(t, events, bounds.steady_after_s)
    out = {}
    for name, err in errors:
        settled = err[steady]
        max_after = float(np.max(np.abs(settled))) if settled.size else None
        bias = float(np.mean(settled)) if settled.size else None
        out[name] = (_rmse(err), max_after, bias)
    return out


def evaluate(record: RunRecord, bounds: BoundsConfig) -> dict:
    """Fault settle times and signal errors of the record's estimates against the bounds.

    Returns
    -------
    dict with keys ``faults`` (one entry per event: name, event, onset_s, magnitude,
    band, settle_time_s, settle_bound_s, pass), ``signals`` (per state and fault: rmse,
    max_abs_error_after_settling, mean_error_after_settling (the signed bias), bound, pass)
    and ``pass``: :func:`judge` of :func:`estimator_metrics`.
    """
    return judge(estimator_metrics(record.t, record.f_true, record.f_est, record.z_true,
                                   record.z_est, record.windows, bounds,
                                   fault_names=record.fault_names,
                                   state_names=record.state_names), bounds, record.state_names)


def judge(metrics: dict, bounds: BoundsConfig, state_names) -> dict:
    """One estimator's :func:`estimator_metrics` against the bounds (see :func:`evaluate`)."""
    faults = []
    for e in metrics["events"]:
        st, bound = e["settle_time_s"], bounds.settle_time_s
        ok = bound is None or (st is not None and st <= bound + 1e-9)
        faults.append({key: e[key] for key in ("name", "kind", "event", "onset_s", "magnitude",
                                               "band", "settle_time_s")}
                      | {"settle_bound_s": bound, "pass": bool(ok)})
    signals = {}
    for name, stats in metrics["signals"].items():
        bound = (bounds.state_error.get(name) if name in state_names
                 else bounds.fault_error.get(name))
        max_after = stats["max_abs_error_after_settling"]
        ok = bound is None or (max_after is not None and max_after <= bound)
        signals[name] = {**stats, "bound": bound, "pass": bool(ok)}
    passed = all(f["pass"] for f in faults) and all(s["pass"] for s in signals.values())
    return {"faults": faults, "signals": signals, "pass": bool(passed)}


def _channel_bands(windows, fault_names, bounds: BoundsConfig) -> dict[str, float]:
    """Per fault channel: ``max(band_rel * largest |step| of its windows, band_abs)``."""
    bands = {}
    for name in fault_names:
        steps = [abs(w.magnitude) for w in windows
                 if w.name == name and w.kind in ADDITIVE_KINDS]
        bands[name] = max(bounds.band_rel * max(steps, default=0.0), bounds.band_abs_for(name))
    return bands


def _convergence(t, f_err, windows, fault_names, bounds: BoundsConfig) -> dict:
    """Time to converge from the initial estimate, per fault channel and overall."""
    events = _event_times(windows, t[-1])
    first = float(events[0]) if events.size else float(t[-1] + (t[1] - t[0]))
    bands = _channel_bands(windows, fault_names, bounds)
    per = {name: (settle_time(t, f_err[:, c], bands[name], float(t[0]), first)
                  if bands[name] > 0 else None)
           for c, name in enumerate(fault_names)}
    # channels without a band (no windows and band_abs = 0) have nothing to converge to
    values = [per[name] for name in fault_names if bands[name] > 0]
    overall = None if any(v is None for v in values) else max(values, default=None)
    return {"per_fault": per, "band": bands, "until_s": first, "all": overall}


def estimator_metrics(t, f_true, f_est, z_true, z_est, windows, bounds: BoundsConfig, *,
                      fault_names, state_names, cost_per_sample_us: float | None = None
                      ) -> dict:
    """Transient and steady metrics of one estimator (any: T-S, EKF, Kalman).

    Parameters
    ----------
    t : (N,) sample times.
    f_true, f_est : (N, nf) true and estimated faults (columns in ``fault_names`` order).
    z_true, z_est : (N, n) true and estimated descriptor states (``state_names`` order).
    windows : list of FaultWindow
    bounds : BoundsConfig
        ``band_rel``, ``band_abs``, ``transient_s``, ``steady_after_s``,
        ``check_fault_ends`` are used; the bounds themselves are not (no pass/fail here).
    fault_names, state_names : sequence of str
    cost_per_sample_us : float, optional
        Measured by the caller, passed through.

    Returns
    -------
    dict
        ``events``: per fault change (as in :func:`evaluate`: name, kind, event,
        onset_s, magnitude, band, settle_time_s) plus ``peak_error``: for *every* fault
        channel, ``max |fh - f|`` over ``[t_event, min(t_event + transient_s, t_next))``
        (``t_next``: the next event on any channel), so the error in fault B after a
        change of fault A (cross-coupling) shows.  The estimate at ``t_event`` is a
        prediction from earlier outputs, so the changed channel's peak is at least
        ``|step|``.
        ``peak_transient_error``: per channel, the largest ``peak_error`` over events.
        ``slowest_settle_s``: the largest settle time (``None`` if one never settled).
        ``convergence``: time to converge from the initial estimate, per channel
        (``per_fault``) and overall (``all``): the settle time of ``settle_time`` from
        ``t[0]`` up to the first event, in the channel's band ``max(band_rel * largest
        |step| of its windows, band_abs)`` (``None``: not converged before the first
        event, or the channel has no band: no windows and ``band_abs = 0``; ``all`` is
        the largest over the channels with a band).
        ``signals``: per state and fault, ``rmse``, ``max_abs_error_after_settling`` and
        ``mean_error_after_settling`` (signed: the bias)
        (the definitions of the module docstring).
        ``cost_per_sample_us``.
    """
    t = np.asarray(t, dtype=float)
    f_err = np.asarray(f_est, dtype=float) - np.asarray(f_true, dtype=float)
    z_err = np.asarray(z_est, dtype=float) - np.asarray(z_true, dtype=float)
    fault_names, state_names = tuple(fault_names), tuple(state_names)
    events = []
    for w, _c, kind, te, t_next, band, st in _fault_events(t, f_err, windows, fault_names,
                                                           bounds):
        seg = (t >= te - 1e-12) & (t < min(te + bounds.transient_s, t_next) - 1e-12)
        peak = {name: float(np.max(np.abs(f_err[seg, j]))) if seg.any() else None
                for j, name in enumerate(fault_names)}
        events.append({"name": w.name, "kind": w.kind, "event": kind, "onset_s": te,
                       "magnitude": w.magnitude, "band": band, "settle_time_s": st,
                       "peak_error": peak})
    peaks = {name: max((e["peak_error"][name] for e in events
                        if e["peak_error"][name] is not None), default=None)
             for name in fault_names}
    settles = [e["settle_time_s"] for e in events]
    slowest = None if any(s is None for s in settles) else max(settles, default=None)
    errors = [(n, z_err[:, i]) for i, n in enumerate(state_names)]
    errors += [(n, f_err[:, i]) for i, n in enumerate(fault_names)]
    stats = _signal_errors(t, errors, _event_times(windows, t[-1]), bounds)
    return {
        "events": events,
        "peak_transient_error": peaks,
        "slowest_settle_s": slowest,
        "convergence": _convergence(t, f_err, windows, fault_names, bounds),
        "signals": {n: {"rmse": r, "max_abs_error_after_settling": m,
                        "mean_error_after_settling": b}
                    for n, (r, m, b) in stats.items()},
        "cost_per_sample_us": None if cost_per_sample_us is None else float(cost_per_sample_us),
    }


def estimators_metrics(record: RunRecord, bounds: BoundsConfig, traces=None, *,
                       ts_cost_per_sample_us: float | None = None) -> dict[str, dict]:
    """:func:`estimator_metrics` for the record's T-S observer and every baseline.

    Parameters
    ----------
    record : RunRecord
        Its ``f_est``/``z_est`` are the T-S observer's.
    bounds : BoundsConfig
    traces : mapping of str to an estimator trace, optional
        Per name, e.g. ``testbed.estimators.registry.run_estimator(...)``: objects with
        ``f_est``, ``z_est`` and ``cost_per_sample_us``.
    ts_cost_per_sample_us : float, optional
        The T-S observer's cost (measured by ``testbed.run.pipeline.estimate``).

    Returns
    -------
    dict
        ``{"ts": {...}, name: {...}, ...}``, the same keys for every estimator (the
        ``estimators`` entry of ``summary.json``).
    """
    def one(f_est, z_est, cost):
        return estimator_metrics(record.t, record.f_true, f_est, record.z_true, z_est,
                                 record.windows, bounds, fault_names=record.fault_names,
                                 state_names=record.state_names, cost_per_sample_us=cost)

    out = {"ts": one(record.f_est, record.z_est, ts_cost_per_sample_us)}
    for name, trace in (traces or {}).items():
        out[name] = one(trace.f_est, trace.z_est, trace.cost_per_sample_us)
    return out
