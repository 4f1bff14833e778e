"""testbed.report writes report.md, its PNG figures and the claims table from run directories."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest_helpers import make_record, slim
from summary_factory import make_run_summary, replace_event, with_channels, write_typed_run_dir

from testbed.errors import BadInputError
from testbed.report import write_report

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
N_SAMPLES = 300


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("runs")
    decay = with_channels(make_record(N_SAMPLES, seed=1, method="decay"))
    # The second run cut to one state and one fault: fewer figures to draw.
    l2 = with_channels(slim(make_record(N_SAMPLES, seed=2, method="l2")))
    l2_summary = make_run_summary(l2, method="l2", beta=0.8)
    # Values a real run may lack: a fault that never settled, a missing condition number.
    l2_summary = replace_event(l2_summary, 1, settle_time_s=None, passed=False)
    l2_summary.synthesis.condition_number = None
    l2_summary.passed = False
    dirs = [
        write_typed_run_dir(root / "paper_decay", decay, make_run_summary(decay, method="decay")),
        write_typed_run_dir(root / "paper_l2", l2, l2_summary),
    ]
    report = write_report(dirs)
    return {"dirs": dirs, "report": report, "records": [decay, l2]}


def _figure_links(text: str) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text)


def test_report_in_first_run_dir(runs):
    assert runs["report"] == runs["dirs"][0] / "report.md"
    assert runs["report"].is_file()


def test_every_figure_is_linked_and_a_png(runs):
    out = runs["report"].parent
    text = runs["report"].read_text()
    on_disk = sorted(p.name for p in out.glob("*.png"))
    linked = _figure_links(text)
    assert sorted(set(linked)) == on_disk
    # Run 1: 2 faults + 6 states + 4 fault changes; run 2 (slim): 1 + 1 + 2; main.png.
    assert len(on_disk) == (2 + 6 + 4) + (1 + 1 + 2) + 1
    assert "main.png" in on_disk
    for name in on_disk:
        data = (out / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE, name
        assert len(data) > 5_000, f"{name} looks empty"


def test_paper_figure_analogues_present(runs):
    text = runs["report"].read_text()
    for k in range(1, 9):
        assert f"Fig. {k} analogue" in text
    assert "actuator fault fa" in text and "sensor fault fs" in text


def _claims(text: str) -> list[list[str]]:
    section = text.split("## Claims of the paper", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        if line.startswith("| ") and not line.startswith("| #"):
            rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]])
    return rows


def test_claims_table(runs):
    rows = _claims(runs["report"].read_text())
    by_claim = {}
    for row in rows:
        by_claim.setdefault(row[0], []).append(row)
    # (1) once: both runs report the same infeasible Theorem (31).
    (theorem,) = by_claim["1"]
    assert "feasible: no" in theorem[3] and "positive semidefinite" in theorem[3]
    assert "not reproduced" in theorem[4]
    # (2) one row per run / method.
    assert len(by_claim["2"]) == 2
    assert "decay" in by_claim["2"][0][2] and "over 4 fault event(s): 0.24 s" in by_claim["2"][0][3]
    assert by_claim["2"][0][4] == "consistent"
    assert "never settled" in by_claim["2"][1][3]
    # (3) one row per run, with the record's weight mismatch.
    assert len(by_claim["3"]) == 2
    for row, record in zip(by_claim["3"], runs["records"], strict=True):
        mismatch = np.max(np.abs(record.mu_true - record.mu_est))
        assert f"= {mismatch:.3g}" in row[3]
    assert by_claim["3"][0][4] == "holds in this run"
    assert "not reproduced" in by_claim["3"][1][4]


def test_tables_and_missing_values(runs):
    text = runs["report"].read_text()
    assert "### Fault events and settling" in text and "### Signal metrics" in text
    assert "| fa | onset | " in text and "| fa | end | " in text and "`motor_angle`" in text
    l2 = text.split("## Run `paper_l2`", 1)[1]
    assert "| condition number of P | n/a |" in l2
    assert "| n/a |" in l2.split("### Fault events and settling", 1)[1]


def test_out_dir_created_and_labels_unique(tmp_path):
    record = with_channels(slim(make_record(60)))
    summary = make_run_summary(record)
    summary.faults = summary.faults[:1]
    a = write_typed_run_dir(tmp_path / "a" / "run", record, summary)
    b = write_typed_run_dir(tmp_path / "b" / "run", record, summary)
    out = tmp_path / "out"
    report = write_report([a, b], out_dir=out)
    assert report == out / "report.md"
    text = report.read_text()
    assert "## Run `run`" in text and "## Run `run_2`" in text
    links = _figure_links(text)
    assert "main.png" in links and "run_fig1_fa.png" in links and "run_2_fig1_fa.png" in links
    assert all((out / name).is_file() for name in links)


@pytest.mark.parametrize("missing", ["summary.json", "record.npz"])
def test_missing_file_is_a_bad_input_naming_dir(tmp_path, missing):
    record = make_record(40)
    run = write_typed_run_dir(tmp_path / "broken_run", record, make_run_summary(record))
    (run / missing).unlink()
    with pytest.raises(BadInputError, match=re.escape(str(run)) + ".*" + re.escape(missing)):
        write_report([run])


def test_no_run_dirs_is_a_bad_input():
    with pytest.raises(BadInputError, match="at least one"):
        write_report([])


def test_unknown_channel_is_not_guessed_from_the_name(tmp_path):
    record = slim(make_record(40))  # windows and columns without a channel
    run = write_typed_run_dir(tmp_path / "run", record, make_run_summary(record))
    text = write_report([run]).read_text()
    assert "Fig. 1 analogue: fault fa and its estimate" in text
    assert "actuator" not in text.split("## Run", 1)[1].split("### Figures", 1)[1]


def test_zoom_uses_the_metrics_band_and_names_the_event(tmp_path, monkeypatch):
    """The band drawn is the summary's ``band`` (as the metrics used), not 5 % of the step."""
    from testbed.report import canvas

    drawn = []
    monkeypatch.setattr(canvas, "save", lambda fig, path: drawn.append((path.name, fig)))
    record = with_channels(slim(make_record(120)))
    summary = make_run_summary(record)
    summary = replace_event(summary, 1, band=0.0123)  # the end of the fa window
    run = write_typed_run_dir(tmp_path / "run", record, summary)
    text = write_report([run]).read_text()
    assert "Zoom 1: fa onset at" in text
    assert "Zoom 2: fa end at" in text and "against its settling band (±0.0123 V)" in text
    fig = dict(drawn)["run_zoom02_fa.png"]
    top, bottom = fig.axes[:2]
    assert "settling band ±0.0123 V" in top.get_legend_handles_labels()[1]
    assert "end" in bottom.get_legend_handles_labels()[1]  # the marker says end, not onset
    (band,) = bottom.patches
    ys = band.get_path().transformed(band.get_patch_transform()).vertices[:, 1]
    np.testing.assert_allclose([ys.min(), ys.max()], [-0.0123, 0.0123], rtol=1e-12)
    assert "run: fa end at t =" in fig.get_suptitle()


def _with_baseline(record, tmp_path, name="run"):
    """``record`` with an ``ekf`` baseline (the T-S estimate delayed by 5 samples and, at
    the first sample of the fs onset, a spike of 40 x the fa step in its fa estimate), and
    a summary whose ``estimators`` are the metrics of both, as the runner computes them."""
    import dataclasses

    from testbed.run.metrics import estimator_metrics
    from testbed.run.summary import EstimatorSummary
    from testbed.scenario import BoundsConfig

    f_ekf = np.vstack([record.f_est[:1].repeat(5, axis=0), record.f_est[:-5]])
    fs_onset = next(w.onset_s for w in record.windows if w.name == "fs")
    k = int(np.searchsorted(record.t, fs_onset - 1e-9))
    f_ekf[k, 0] += 40 * 0.3
    record = dataclasses.replace(record, baselines={"ekf": (record.z_est.copy(), f_ekf)})
    summary = make_run_summary(record)
    bounds = BoundsConfig()
    summary.estimators = {
        est: EstimatorSummary.from_dict(estimator_metrics(
            record.t, record.f_true, f, record.z_true, record.z_est, record.windows, bounds,
            fault_names=record.fault_names, state_names=record.state_names,
            cost_per_sample_us=cost), source="test")
        for est, f, cost in (("ts", record.f_est, 20.0), ("ekf", f_ekf, 100.0))}
    return write_typed_run_dir(tmp_path / name, record, summary), record


def test_estimator_overlay_per_fault(tmp_path, monkeypatch):
    from testbed.recording.styles import ESTIMATOR_COLOURS
    from testbed.report import canvas

    drawn = {}
    monkeypatch.setattr(canvas, "save", lambda fig, path: drawn.__setitem__(path.name, fig))
    run, record = _with_baseline(with_channels(make_record(N_SAMPLES, seed=3)), tmp_path)
    text = write_report([run]).read_text()
    for fault in ("fa", "fs"):
        assert f"run_estimators_{fault}.png" in _figure_links(text)
        fig = drawn[f"run_estimators_{fault}.png"]
        top, settle, cross = fig.axes
        labels = top.get_legend_handles_labels()[1]
        assert labels[-3:] == ["injected fault", "ts estimate", "ekf estimate"]
        assert settle.get_title().startswith(f"settling after {fault} onset")
        assert cross.get_title().startswith(f"cross-coupling: {fault} after")
        j = record.fault_names.index(fault)
        # the overlay draws the record's own arrays: truth, the T-S and the EKF estimate
        truth, ts, ekf = (line.get_ydata() for line in top.get_lines()[:3])
        np.testing.assert_array_equal(truth, record.f_true[:, j])
        np.testing.assert_array_equal(ts, record.f_est[:, j])
        np.testing.assert_array_equal(ekf, record.baselines["ekf"][1][:, j])
        # each estimator in the colour it has in the Rerun views (one definition)
        colours = [line.get_color() for line in top.get_lines()[1:3]]
        assert colours == [tuple(c / 255 for c in ESTIMATOR_COLOURS[e]) for e in ("ts", "ekf")]
    # fa: the EKF's 12 V spike (40 x the 0.3 V step) clips the whole-run axis to the
    # fault's scale, [-1, 2] x 0.3 V, and says so.
    top = drawn["run_estimators_fa.png"].axes[0]
    np.testing.assert_allclose(top.get_ylim(), (-0.3, 0.6), rtol=1e-12)
    assert any("ekf's transient peaks reach" in t.get_text() for t in top.texts)
    # the report's comparison table has both estimators and the cross-coupling row
    section = text.split("### Estimators compared", 1)[1].split("### Certificate", 1)[0]
    assert "| metric | T-S observer (`ts`) | extended Kalman filter (`ekf`) |" in section
    assert "| fa: peak error after the other faults' changes (cross-coupling) |" in section
    assert "**ts**" in section.split("fa: cross-coupling peak", 1)[1]


def test_no_overlay_without_baselines(runs):
    text = runs["report"].read_text()
    assert "_estimators_" not in text


def test_older_summary_sections_say_what_is_missing(runs):
    """The fixture's summaries have no estimators, certificate or model section."""
    text = runs["report"].read_text()
    decay = text.split("## Run `paper_decay`", 1)[1].split("## Run `paper_l2`", 1)[0]
    assert "summary.json has no estimators section" in decay
    assert "No certificate in summary.json: written before runs certified their gains" in decay
    assert "summary.json has no model section (an older run)" in decay


def test_overview_leaves_out_runs_with_other_fault_windows(tmp_path, monkeypatch):
    import dataclasses

    from testbed.plant.signals import FaultWindow
    from testbed.report import canvas

    drawn = {}
    monkeypatch.setattr(canvas, "save", lambda fig, path: drawn.__setitem__(path.name, fig))
    record = with_channels(slim(make_record(80)))
    other = dataclasses.replace(record, windows=[FaultWindow("fa", "step", 0.1, 0.5, 0.2)])
    dirs = [write_typed_run_dir(tmp_path / name, rec, make_run_summary(rec))
            for name, rec in (("a", record), ("b", record), ("c", other))]
    text = write_report(dirs, tmp_path / "out").read_text()
    assert ("The overview shows `a`, `b`: the runs with the fault windows of `a`; `c` injects "
            "other faults (see its section).") in text
    top = drawn["main.png"].axes[0]
    labels = top.get_legend_handles_labels()[1]
    assert [lab for lab in labels if lab.startswith("estimate")] == [
        "estimate, a (decay, β = 0.9)", "estimate, b (decay, β = 0.9)"]


def test_region_decay_figure_marks_where_nothing_is_certified(tmp_path, monkeypatch):
    from testbed.report import canvas, figures

    drawn = {}
    monkeypatch.setattr(canvas, "save", lambda fig, path: drawn.__setitem__(path.name, fig))
    curves = {"decay": ([10, 20, 30, 40], [0.83, 0.85, None, None]),
              "meanvalue": ([10, 20, 30, 40], [0.80, 0.81, 0.95, 0.99])}
    figures.region_decay_figure(curves, tmp_path / "region_decay.png", beta=0.9)
    ax = drawn["region_decay.png"].axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_array_equal(lines["decay"].get_ydata(), [0.83, 0.85, np.nan, np.nan])
    np.testing.assert_array_equal(lines["meanvalue"].get_ydata(), [0.80, 0.81, 0.95, 0.99])
    # one "x" for decay at its first uncertified region (30 deg), on the decay-1 line;
    # none for meanvalue, certified everywhere
    marks = [line for line in ax.get_lines() if line.get_marker() == "x"]
    assert len(marks) == 1
    assert (list(marks[0].get_xdata()), list(marks[0].get_ydata())) == ([30.0], [1.0])
    assert {"decay 1 (no convergence proven)", "target decay 0.9"} <= set(lines)


def test_recording_links_stay_beside_the_report(tmp_path, monkeypatch):
    """A report next to its runs links the .rrd; one elsewhere (docs/report seen from runs/,
    or another folder) names it instead of linking a path that climbs out to it."""
    from testbed.report import canvas

    monkeypatch.setattr(canvas, "save", lambda fig, path: None)
    record = with_channels(slim(make_record(40)))
    run = write_typed_run_dir(tmp_path / "runs" / "paper", record, make_run_summary(record))
    (run / "paper.rrd").write_bytes(b"not read by the report")
    beside = write_report([run], tmp_path / "runs" / "report").read_text()
    assert "Rerun recording: [`../paper/paper.rrd`](../paper/paper.rrd)" in beside
    assert "| directory | `../paper` |" in beside
    far = write_report([run], tmp_path / "docs" / "report").read_text()
    assert "Rerun recording: `paper.rrd` in the run directory `paper`, not shipped" in far
    assert "| directory | `paper` (not beside this report) |" in far
    assert "../.." not in far
