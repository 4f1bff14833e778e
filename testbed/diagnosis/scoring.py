"""Scoring alarms against the injected faults: detections, delays, isolation, false alarms.

Definitions (``docs/diagnosis.md``, "Scoring", has them with the formulas). Samples
``t_k``, alarms ``a_{c,k}`` per fault channel ``c``; the diagnoser's alarm is
``A_k = OR_c a_{c,k}``. An *episode* ``w`` is one fault window on channel ``c_w`` over
``[on_w, end_w)`` (an intermittent fault: one per on-pulse).

attribution interval
    ``I_w = [on_w, end_w + clear_allowance_s)``: an alarm in it may be the fault's.
covered samples
    those before ``arm_after_s`` and those in some ``I_w``; the others are fault-free.
false alarm
    a maximal run of consecutive fault-free samples with ``A_k = 1`` (an alarm raised
    inside some ``I_w`` that lasts past its end counts once, from the end of ``I_w``: it
    failed to clear in time). ``false_alarms_per_hour = false_alarms / fault_free_s * 3600``.
detection of ``w``
    the first sample ``k_d`` in ``I_w`` after the onset sample (the estimate of the onset
    sample is a prediction from outputs before the fault) at which some channel's alarm
    rises (off at ``k_d - 1``, on at ``k_d``); ``delay_s = t_{k_d} - on_w``. Also
    detected, with delay 0 (``continuing``), when ``c_w``'s alarm is on at the onset and
    the sample before the onset lies in an earlier episode of ``c_w``'s attribution
    interval (one alarm spanning two pulses of an intermittent fault). Otherwise missed.
first alarm, isolation
    ``first_alarm``: the channels whose alarm rises at ``k_d`` (``[c_w]`` when
    continuing). ``isolated``: ``c_w`` is among them and every one of them is covered at
    ``k_d`` by an attribution interval of its own (a channel that is not faulty then
    alarmed first, or as first, is a wrong isolation).
isolation delay
    ``isolation_delay_s``: from the onset to the first rise of ``c_w``'s own alarm in
    ``I_w`` (0 when continuing; None when ``c_w`` never alarmed): the time to name the
    faulty channel, as ``delay_s`` is the time to say "a fault".
wrong-channel alarm
    ``wrong_channel``: the channels other than ``c_w`` that are alarmed at some sample of
    ``I_w`` not covered by an attribution interval of their own (cross-coupling).
time to clear
    ``clear_s``: from ``end_w`` to the first sample ``k_c >= k_end`` from which ``c_w``'s
    alarm stays off up to ``end_w + clear_allowance_s`` (``0`` when it is off throughout);
    when it is still on at the allowance's end, to the first sample after that with the
    alarm off (the excess is a false alarm). ``None`` when the window does not end within
    the run or the alarm stays on until the next episode of ``c_w`` or the run's end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Episode", "episodes", "false_alarm_runs", "score_alarms"]


@dataclass(frozen=True)
class Episode:
    """One fault window as the scoring sees it."""

    name: str
    kind: str
    onset_s: float
    end_s: float
    column: int


def episodes(windows, fault_names: Sequence[str]) -> list[Episode]:
    """The windows as :class:`Episode`, sorted by onset (ties: channel order)."""
    eps = [Episode(w.name, w.kind, float(w.onset_s), float(w.end_s),
                   list(fault_names).index(w.name)) for w in windows]
    return sorted(eps, key=lambda e: (e.onset_s, e.column))


def _in(t: np.ndarray, start: float, stop: float) -> np.ndarray:
    return (t >= start - 1e-12) & (t < stop - 1e-12)


def false_alarm_runs(on: np.ndarray) -> int:
    """Number of maximal runs of true samples."""
    on = np.asarray(on, dtype=bool)
    return int(np.count_nonzero(on[1:] & ~on[:-1]) + (on.size > 0 and on[0]))


def _rises(a: np.ndarray) -> np.ndarray:
    prev = np.zeros_like(a)
    prev[1:] = a[:-1]
    return a & ~prev


def _detection(a: np.ndarray, rises: np.ndarray, ep: Episode, own: np.ndarray,
               cover: list[np.ndarray], names: list[str]):
    """``(k_d or None, first_alarm, continuing)`` of one episode."""
    span = np.flatnonzero(own)
    if span.size == 0:
        return None, [], False
    k_on = span[0]
    c = ep.column
    if a[k_on, c] and k_on > 0 and cover[c][k_on - 1] and not rises[k_on, c]:
        return k_on, [names[c]], True
    # the estimate of the onset sample predicts it from the outputs before the fault
    # (x_{k|k-1}): a rise there cannot be the fault's, so detection starts one sample later
    hits = np.flatnonzero(rises[span[1:]].any(axis=1))
    if hits.size == 0:
        return None, [], False
    k_d = span[1:][hits[0]]
    return k_d, [names[j] for j in np.flatnonzero(rises[k_d])], False


def _clear_s(t: np.ndarray, a_c: np.ndarray, ep: Episode, allowance: float,
             next_onset: float) -> float | None:
    """Time from the episode's end until its channel's alarm is off for good within the
    allowance (or, if it is on at the allowance's end, until it first goes off after it)."""
    if ep.end_s > t[-1] + 1e-12:
        return None
    after = np.flatnonzero((t >= ep.end_s - 1e-12) & (t < next_onset - 1e-12))
    if after.size == 0:
        return None
    inside = after[t[after] < ep.end_s + allowance - 1e-12]
    if inside.size and not a_c[inside[-1]]:
        on = inside[a_c[inside]]
        k_c = inside[0] if on.size == 0 else on[-1] + 1
    else:
        rest = after[inside.size:]
        off = rest[~a_c[rest]]
        if off.size == 0:
            return None
        k_c = off[0]
    return max(0.0, float(t[k_c] - ep.end_s))


def score_alarms(t: np.ndarray, a: np.ndarray, fault_names: Sequence[str], windows, *,
                 arm_after_s: float, clear_allowance_s: float) -> dict:
    """Score one estimator's alarms ``a`` (``(N, nf)`` bool) against the fault windows.

    Returns
    -------
    dict
        ``events`` (per episode: ``name``, ``kind``, ``onset_s``, ``end_s``, ``detected``,
        ``delay_s``, ``first_alarm``, ``isolated``, ``isolation_delay_s``, ``continuing``,
        ``wrong_channel``, ``clear_s``), ``detected``, ``missed``, ``isolated``, ``false_alarms``,
        ``false_alarms_by_channel``, ``fault_free_s``, ``false_alarms_per_hour`` (None
        without a fault-free sample); definitions in the module docstring.
    """
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=bool).reshape(t.size, -1)
    names = list(fault_names)
    eps = episodes(windows, names)
    covered = t < arm_after_s - 1e-12
    cover = [np.zeros(t.size, dtype=bool) for _ in names]
    for ep in eps:
        mask = _in(t, ep.onset_s, ep.end_s + clear_allowance_s)
        cover[ep.column] |= mask
        covered |= mask
    rises = _rises(a)
    events = []
    for ep in eps:
        own = _in(t, ep.onset_s, ep.end_s + clear_allowance_s)
        k_d, first, continuing = _detection(a, rises, ep, own, cover, names)
        isolated = None
        if k_d is not None:
            legit = {names[j] for j in range(len(names)) if cover[j][k_d]}
            isolated = names[ep.column] in first and set(first) <= legit
        after = np.flatnonzero(own)[1:]  # as for detection: from the sample after the onset
        own_rise = after[rises[after, ep.column]]
        own_delay = (0.0 if continuing else None if own_rise.size == 0
                     else max(0.0, float(t[own_rise[0]] - ep.onset_s)))
        wrong = [names[j] for j in range(len(names))
                 if j != ep.column and np.any(a[own, j] & ~cover[j][own])]
        later = [e.onset_s for e in eps if e.column == ep.column and e.onset_s > ep.onset_s]
        events.append({
            "name": ep.name, "kind": ep.kind, "onset_s": ep.onset_s, "end_s": ep.end_s,
            "detected": k_d is not None,
            "delay_s": None if k_d is None else max(0.0, float(t[k_d] - ep.onset_s)),
            "first_alarm": first, "isolated": isolated, "isolation_delay_s": own_delay,
            "continuing": continuing,
            "wrong_channel": wrong,
            "clear_s": _clear_s(t, a[:, ep.column], ep, clear_allowance_s,
                                min(later, default=np.inf)),
        })
    free = ~covered
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    fault_free_s = dt * int(np.count_nonzero(free))
    false = false_alarm_runs(a.any(axis=1) & free)
    detected = sum(e["detected"] for e in events)
    return {
        "events": events,
        "detected": detected,
        "missed": len(events) - detected,
        "isolated": sum(bool(e["isolated"]) for e in events),
        "false_alarms": false,
        "false_alarms_by_channel": {n: false_alarm_runs(a[:, j] & free)
                                    for j, n in enumerate(names)},
        "fault_free_s": fault_free_s,
        "false_alarms_per_hour": false / fault_free_s * 3600.0 if fault_free_s > 0 else None,
    }
