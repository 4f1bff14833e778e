"""What is proven about a run: its gains' mean-value certificate and whether the run stayed
inside the proven region (issue 9; method.md section 9).

Pure: a function of the typed :class:`~testbed.run.summary.RunSummary`.  The certificate is
one quadratic Lyapunov function that decays at rate ``decay`` per sample while
``|θl|, |θ̂l| <= region_rad``, with the rule weights computed from the estimate (the
premise is not measured).  A run is *covered* when its gains are certified on the region
and neither the plant's link angle nor its estimate left the region after the initial
transient (``after_s``).

The proof is about the error dynamics of the observer's own T-S model.  The MuJoCo plant
differs from that model at least by its discretisation (which shows as the small bias
after settling); when its parameters or unmodelled effects differ too
(:mod:`testbed.report.mismatch`), the finding is ``covered on the model``: the run stayed
in the region, but the proof says nothing about the plant-model difference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from testbed.report.mismatch import plant_model_finding
from testbed.report.text import fmt
from testbed.run.summary import RunSummary

__all__ = ["SCOPE", "CertificateFinding", "certificate_finding"]

Status = Literal["covered", "covered on the model", "left", "not certified", "absent"]

SCOPE = ("The proof concerns the error dynamics of the observer's own model; the MuJoCo plant "
         "differs from it at least by its discretisation, which the certificate does not "
         "bound.")
"""Said beside every certificate in the report."""


@dataclass(frozen=True)
class CertificateFinding:
    """The certificate of one run, judged.

    Attributes
    ----------
    status : {"covered", "covered on the model", "left", "not certified", "absent"}
        ``covered``: certified and the run stayed inside; ``covered on the model``: the
        same, but the plant's parameters or effects differ from the model's;
        ``left``: certified but the run left the region; ``not certified``: no decay < 1
        proven on the region; ``absent``: ``summary.json`` has no certificate section.
    text : str
        One sentence saying so (for the report and the claims table).
    rows : list of [quantity, value]
        The section's table (empty when absent).
    """

    status: Status
    text: str
    rows: list[list[str]]

    @property
    def covered(self) -> bool:
        """True when the whole run (after its initial transient) is covered by the proof."""
        return self.status == "covered"


def _region_text(region_rad: float) -> str:
    return (f"|θl|, |θ̂l| ≤ {fmt(region_rad, '.3f', unit='rad')} "
            f"({fmt(math.degrees(region_rad), '.1f')}°)")


def _absent_reason(summary: RunSummary) -> str:
    """Why a summary has no certificate, from what it does say (never a guess)."""
    if not summary.synthesis.feasible:
        return "the synthesis was infeasible, so there are no gains to certify"
    if summary.observer.discretisation != "euler":
        return (f"the mean-value certificate needs the Euler model (its rules reproduce "
                f"sin θl exactly); this run's observer uses "
                f"discretisation = {summary.observer.discretisation!r}")
    return "written before runs certified their gains (an older run)"


def certificate_finding(summary: RunSummary) -> CertificateFinding:
    """Judge ``summary.certificate`` (see :class:`CertificateFinding`)."""
    c = summary.certificate
    if c is None:
        return CertificateFinding(
            "absent", f"no certificate in summary.json: {_absent_reason(summary)}", [])
    region = _region_text(c.region_rad)
    rows = [["certificate", f"{c.kind} (common quadratic Lyapunov function, weights from "
                            "the estimate)"],
            ["region", region],
            ["certified decay per sample", fmt(c.decay, ".4f") if c.certified else "none"],
            ["largest |θl| of the plant in the run", fmt(summary.max_abs_link_angle, ".3f",
                                                          unit="rad")],
            ["checked after", fmt(c.after_s, unit="s")],
            ["left the region at", "never" if c.left_region_at_s is None
             else fmt(c.left_region_at_s, ".4g", unit="s")]]
    if not c.certified:
        text = f"no decay < 1 is proven on {region}: {fmt(c.reason)}"
        return CertificateFinding("not certified", text, rows + [["reason", fmt(c.reason)]])
    proven = f"decay {fmt(c.decay, '.4f')} per sample proven on {region}"
    if c.left_region_at_s is None:
        text = (f"covered by a proof: {proven}, and the plant and the estimate stayed "
                f"inside after t = {fmt(c.after_s, unit='s')}")
        plant = plant_model_finding(summary)
        if plant.status == "differ":
            text += (f"; but the proof is for the observer's model and this plant is not "
                     f"that model ({plant.text.removeprefix('plant ≠ model: ')})")
            return CertificateFinding("covered on the model", text, rows)
        return CertificateFinding("covered", text, rows)
    text = (f"{proven}, but the run left that region at "
            f"t = {fmt(c.left_region_at_s, '.4g', unit='s')}: not covered from then on")
    return CertificateFinding("left", text, rows)
