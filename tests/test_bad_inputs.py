"""The bad-input corpus: every class of bad input through the command line (issue 10).

Each case writes its files into a fresh directory, runs ``testbed ...`` in-process with
that directory as the working directory, and asserts: exit code 2, exactly one line on
stderr, no traceback, the line names the culprit (file and field, or the flag), and nothing
in the directory was written, removed or changed (``runs/`` included: the default output
directory must not even be created). ``testbed report`` has its own corpus in
tests/test_report_cli.py, sweep files more in tests/test_sweep.py.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from conftest_helpers import OWN_MODEL, REPO

from testbed.cli import main
from testbed.plant import DEFAULT_MJCF as ROBOT

WORN = REPO / "mjcf" / "flexible_joint_robot_worn.xml"

#: A valid short scenario; cases append to it or replace lines.
BASE = f'''name = "short"
horizon_s = 4.0
[plant]
mjcf = "{ROBOT}"
[[faults]]
channel = "actuator"
start_s = 1.0
end_s = 3.0
magnitude = 0.3
'''


def scenario(extra: str = "", *, top: str = "", base: str = BASE) -> str:
    """The base scenario with top-level keys ``top`` first and tables ``extra`` last."""
    return top + base + extra


SWEEP = 'scenario = "short.toml"\n'

# (id, files {name: text}, argv, substrings the one stderr line must contain)
CASES = [
    # ------------------------------------------------------------ scenario files
    ("scenario-name-typo", {}, ["run", "papr"], ["papr", "no such scenario", "testbed list"]),
    ("unknown-key", {"s.toml": scenario(top="colour = 'red'\n")}, ["run", "s.toml"],
     ["s.toml", "colour"]),
    ("unknown-table-key", {"s.toml": scenario("[observer]\nbeeta = 0.9\n")}, ["run", "s.toml"],
     ["s.toml", "observer.beeta"]),
    ("horizon-string", {"s.toml": scenario(base=BASE.replace("4.0", '"long"', 1))},
     ["run", "s.toml"], ["s.toml", "horizon_s"]),
    ("horizon-nan", {"s.toml": scenario(base=BASE.replace("4.0", "nan", 1))}, ["run", "s.toml"],
     ["s.toml", "horizon_s"]),
    ("horizon-inf", {"s.toml": scenario(base=BASE.replace("4.0", "inf", 1))}, ["run", "s.toml"],
     ["s.toml", "horizon_s"]),
    ("horizon-negative", {"s.toml": scenario(base=BASE.replace("4.0", "-4.0", 1))},
     ["run", "s.toml"], ["s.toml", "horizon_s"]),
    ("horizon-huge", {"s.toml": scenario(base=BASE.replace("4.0", "1e9", 1))},
     ["run", "s.toml"], ["s.toml", "horizon_s", "samples"]),
    ("timestep-tiny", {"s.toml": scenario(base=BASE.replace(f'mjcf = "{ROBOT}"',
                                                         f'mjcf = "{ROBOT}"\ntimestep_s = 1e-7'))},
     ["run", "s.toml"], ["s.toml", "timestep_s"]),
    ("seed-negative", {"s.toml": scenario(top="seed = -1\n")}, ["run", "s.toml"],
     ["s.toml", "seed"]),
    ("seed-float", {"s.toml": scenario(top="seed = 1.5\n")}, ["run", "s.toml"],
     ["s.toml", "seed"]),
    ("sample-time-not-a-multiple", {"s.toml": scenario("[sampling]\nsample_time_s = 0.0125\n")},
     ["run", "s.toml"], ["s.toml", "sample_time_s"]),
    ("unknown-output", {"s.toml": scenario("[sampling]\noutputs = ['motor_angle', 'torque']\n")},
     ["run", "s.toml"], ["s.toml", "sampling.outputs"]),
    ("fault-output-not-measured", {"s.toml": scenario(
        "[sampling]\noutputs = ['motor_angle']\nsensor_fault_output = 'link_angle'\n")},
     ["run", "s.toml"], ["s.toml", "sensor_fault_output"]),
    ("fault-after-horizon", {"s.toml": scenario(
        "[[faults]]\nchannel = 'sensor'\nstart_s = 9.0\nend_s = 10.0\nmagnitude = 0.05\n")},
     ["run", "s.toml"], ["s.toml", "faults[1].start_s"]),
    ("faults-overlap", {"s.toml": scenario(
        "[[faults]]\nchannel = 'actuator'\nstart_s = 2.0\nend_s = 3.5\nmagnitude = 0.1\n")},
     ["run", "s.toml"], ["s.toml", "overlap"]),
    ("stuck-actuator", {"s.toml": scenario(
        "[[faults]]\nchannel = 'actuator'\nkind = 'stuck'\nstart_s = 3.5\nend_s = 3.9\n")},
     ["run", "s.toml"], ["s.toml", "faults.1", "stuck"]),
    ("fault-zero-magnitude", {"s.toml": scenario(base=BASE.replace("magnitude = 0.3",
                                                                 "magnitude = 0.0"))},
     ["run", "s.toml"], ["s.toml", "faults.0", "magnitude"]),
    ("method-unknown", {"s.toml": scenario("[observer]\nmethod = 'magic'\n")}, ["run", "s.toml"],
     ["s.toml", "observer.method"]),
    ("beta-in-file", {"s.toml": scenario("[observer]\nbeta = 1.5\n")}, ["run", "s.toml"],
     ["s.toml", "observer.beta"]),
    ("robust-without-box", {"s.toml": scenario("[observer]\nmethod = 'robust'\n")},
     ["run", "s.toml"], ["s.toml", "robust_scale"]),
    ("robust-box-reversed", {"s.toml": scenario(
        "[observer]\nmethod = 'robust'\nrobust_scale = { spring_stiffness = [1.05, 0.95] }\n")},
     ["run", "s.toml"], ["s.toml", "robust_scale.spring_stiffness"]),
    ("flag-robust-without-box", {"s.toml": scenario()}, ["run", "s.toml", "--method", "robust"],
     ["--method robust", "robust_scale"]),
    ("region-beyond-pi", {"s.toml": scenario("[observer]\nregion_rad = 4.0\n")},
     ["run", "s.toml"], ["s.toml", "observer.region_rad"]),
    ("initial-estimate-length", {"s.toml": scenario("[observer]\ninitial_estimate = [0, 0]\n")},
     ["run", "s.toml"], ["s.toml", "initial_estimate"]),
    ("baseline-unknown", {"s.toml": scenario(top="baselines = ['ukf']\n")}, ["run", "s.toml"],
     ["s.toml", "baselines"]),
    ("baseline-twice", {"s.toml": scenario(top="baselines = ['ekf', 'ekf']\n")},
     ["run", "s.toml"], ["s.toml", "baselines"]),
    ("perturb-unknown-parameter", {"s.toml": scenario(
        "[plant.perturb]\nscale = { mass = 1.1 }\n")}, ["run", "s.toml"],
     ["s.toml", "plant.perturb.scale"]),
    ("perturb-zero-factor", {"s.toml": scenario(
        "[plant.perturb]\nscale = { spring_stiffness = 0.0 }\n")}, ["run", "s.toml"],
     ["s.toml", "plant.perturb.scale.spring_stiffness"]),
    ("perturb-unphysical", {"s.toml": scenario(
        "[plant.perturb]\nscale = { link_mass = 2.5 }\n")}, ["run", "s.toml"],
     ["s.toml", "plant.perturb.scale", "link_mass"]),
    ("perturb-negative-friction", {"s.toml": scenario(
        "[plant.perturb]\nmotor_frictionloss_nm = -0.1\n")}, ["run", "s.toml"],
     ["s.toml", "plant.perturb.motor_frictionloss_nm"]),
    ("perturb-delay-float", {"s.toml": scenario(
        "[plant.perturb]\nmeasurement_delay_samples = 1.5\n")}, ["run", "s.toml"],
     ["s.toml", "measurement_delay_samples"]),
    ("name-with-slash", {"s.toml": scenario(base=BASE.replace('"short"', '"../up"'))},
     ["run", "s.toml"], ["s.toml", "name"]),
    ("name-too-long", {"s.toml": scenario(base=BASE.replace('"short"', '"' + "n" * 300 + '"'))},
     ["run", "s.toml"], ["s.toml", "name"]),
    ("reserved-path-key", {"s.toml": scenario(top="path = 'x'\n")}, ["run", "s.toml"],
     ["s.toml", "path"]),
    ("not-toml", {"s.toml": "name = \n"}, ["run", "s.toml"], ["s.toml", "TOML"]),
    ("not-utf8", {"s.toml": b"name = '\xff\xfe'\n"}, ["run", "s.toml"], ["s.toml"]),
    ("missing-file", {}, ["run", "nowhere.toml"], ["nowhere.toml"]),
    ("plant-mjcf-missing", {"s.toml": scenario(base=BASE.replace(str(ROBOT), "nope.xml"))},
     ["run", "s.toml"], ["s.toml", "plant.mjcf"]),
    ("model-mjcf-missing", {"s.toml": scenario("[model]\nmjcf = 'nope.xml'\n")},
     ["run", "s.toml"], ["s.toml", "model.mjcf"]),
    # ------------------------------------------------------------------- MJCF files
    ("mjcf-malformed", {"bad.xml": "<mujoco><worldbody>", "s.toml": scenario(
        base=BASE.replace(str(ROBOT), "bad.xml"))}, ["run", "s.toml"],
     ["s.toml", "plant.mjcf", "bad.xml"]),
    ("mjcf-no-link-joint", {"nolink.xml": ROBOT.read_text().replace('name="link"/>', '/>'),
                            "s.toml": scenario(base=BASE.replace(str(ROBOT), "nolink.xml"))},
     ["run", "s.toml"], ["s.toml", "nolink.xml", "link"]),
    ("mjcf-slide-link", {"slide.xml": ROBOT.read_text().replace(
        '<joint name="link"/>', '<joint name="link" type="slide"/>'),
        "s.toml": scenario(base=BASE.replace(str(ROBOT), "slide.xml"))},
     ["run", "s.toml"], ["s.toml", "slide.xml", "joint 'link'"]),
    ("model-with-friction", {"s.toml": scenario(f"[model]\nmjcf = '{WORN}'\n")},
     ["run", "s.toml"], ["s.toml", "model.mjcf", "friction"]),
    ("model-sector-zero", {"s.toml": scenario("[model]\nsector_rad = 0.0\n")},
     ["run", "s.toml"], ["s.toml", "model.sector_rad", "(0, pi]"]),
    ("model-sector-beyond-pi", {"s.toml": scenario("[model]\nsector_rad = 3.2\n")},
     ["run", "s.toml"], ["s.toml", "model.sector_rad", "(0, pi]"]),
    ("model-sector-meanvalue", {"s.toml": scenario(
        "[model]\nsector_rad = 0.3\n[observer]\nmethod = 'meanvalue'\n")},
     ["run", "s.toml"], ["s.toml", "model.sector_rad", "meanvalue"]),
    ("model-sector-lipschitz", {"s.toml": scenario(
        "[model]\nsector_rad = 0.3\n[observer]\nmethod = 'lipschitz'\n")},
     ["run", "s.toml"], ["s.toml", "model.sector_rad", "lipschitz"]),
    ("model-sector-certify", {"s.toml": scenario("[model]\nsector_rad = 0.3\n")},
     ["certify", "s.toml"], ["s.toml", "model.sector_rad", "mean-value"]),
    # ------------------------------------------------------------------ model files
    ("model-sample-time-nan", {"m.toml": OWN_MODEL.replace("0.01\n", "nan\n", 1)},
     ["synth", "--model", "m.toml"], ["m.toml", "sample_time"]),
    ("model-sample-time-negative", {"m.toml": OWN_MODEL.replace("0.01\n", "-0.01\n", 1)},
     ["synth", "--model", "m.toml"], ["m.toml", "sample_time"]),
    ("model-sample-time-string", {"m.toml": OWN_MODEL.replace("0.01\n", "'fast'\n", 1)},
     ["synth", "--model", "m.toml"], ["m.toml", "sample_time"]),
    ("model-missing-key", {"m.toml": OWN_MODEL.replace("C = [[1,0,0],[0,1,0]]\n", "")},
     ["synth", "--model", "m.toml"], ["m.toml", "C"]),
    ("model-ragged", {"m.toml": OWN_MODEL.replace("C = [[1,0,0],[0,1,0]]",
                                                  "C = [[1,0],[0,1,0]]")},
     ["synth", "--model", "m.toml"], ["m.toml", "C"]),
    ("model-complex", {"m.toml": OWN_MODEL.replace("B = [[0],[1],[0.5]]",
                                                   "B = [[0],[1],['1+2j']]")},
     ["synth", "--model", "m.toml"], ["m.toml", "B"]),
    ("model-not-toml", {"m.toml": "A = [[\n"}, ["synth", "--model", "m.toml"], ["m.toml"]),
    # finite entries whose elimination of Z2 (A12 A22^-1 A21 ~ 1e400) overflows
    ("model-entries-1e200", {"m.toml": OWN_MODEL.replace(
        "[[0.9,0.1,0.05],[0,0.8,0.1],[0.3,0.1,-1]]",
        "[[0.9,0.1,1e200],[0,0.8,0.1],[1e200,0.1,-1]]")},
     ["synth", "--model", "m.toml"], ["m.toml: ", "overflows in Q"]),
    ("model-and-scenario", {"m.toml": OWN_MODEL}, ["synth", "paper", "--model", "m.toml"],
     ["--model"]),
    # ------------------------------------------------------------ command-line values
    ("flag-beta-above-one", {"s.toml": scenario()}, ["run", "s.toml", "--beta", "1.5"],
     ["--beta"]),
    ("flag-beta-nan", {"s.toml": scenario()}, ["run", "s.toml", "--beta", "nan"], ["--beta"]),
    ("flag-beta-word", {"s.toml": scenario()}, ["run", "s.toml", "--beta", "fast"], ["--beta"]),
    ("flag-method-unknown", {"s.toml": scenario()}, ["run", "s.toml", "--method", "magic"],
     ["--method"]),
    ("flag-unknown", {"s.toml": scenario()}, ["run", "s.toml", "--colour"], ["--colour"]),
    ("no-command", {}, [], ["command"]),
    ("synth-beta", {}, ["synth", "--beta", "2"], ["--beta"]),
    ("certify-region-negative", {}, ["certify", "--region-rad", "-1"], ["region"]),
    ("certify-gains-missing", {}, ["certify", "--gains", "nowhere.json"],
     ["--gains", "nowhere.json"]),
    ("certify-gains-wrong-shape", {"g.json": '{"gains": [[1, 2], [3, 4]]}'},
     ["certify", "--gains", "g.json"], ["g.json"]),
    # ------------------------------------------------------------- [control] (issue 19)
    ("control-unknown-estimator", {"s.toml": scenario("[control]\naccommodate = 'magic'\n")},
     ["run", "s.toml"], ["s.toml", "control.accommodate", "magic"]),
    ("control-estimator-file-missing",
     {"s.toml": scenario("[control]\naccommodate = 'nowhere.py:Obs'\n")}, ["run", "s.toml"],
     ["s.toml", "control.accommodate", "nowhere.py"]),
    ("control-compare-unknown",
     {"s.toml": scenario("[control]\naccommodate = 'ts'\ncompare = ['none', 'ukf']\n")},
     ["run", "s.toml"], ["s.toml", "control.compare[1]", "ukf"]),
    ("control-compare-twice", {"s.toml": scenario("[control]\ncompare = ['true', 'true']\n")},
     ["run", "s.toml"], ["s.toml", "control.compare"]),
    ("control-correct-no-sensor-fault",
     {"s.toml": scenario("[control]\naccommodate = 'ts'\ncorrect = ['motor_angle']\n")},
     ["run", "s.toml"], ["s.toml", "control.correct", "motor_angle", "carries no sensor fault"]),
    ("control-correct-without-fs-channel",
     {"s.toml": scenario("[sampling]\nsensor_fault_output = 'none'\n[control]\n"
                         "correct = ['link_angle']\n")},
     ["run", "s.toml"], ["s.toml", "control.correct", "link_angle"]),
    ("control-negative-link-gain", {"s.toml": scenario("[control]\nlink_kp = -8.0\n")},
     ["run", "s.toml"], ["s.toml", "control.link_kp"]),
    ("control-negative-motor-gain", {"s.toml": scenario("[control]\nmotor_kd = -0.1\n")},
     ["run", "s.toml"], ["s.toml", "control.motor_kd"]),
    ("control-unknown-key", {"s.toml": scenario("[control]\nkp = 1.0\n")},
     ["run", "s.toml"], ["s.toml", "control.kp"]),
    ("control-with-input", {"s.toml": scenario("[input]\nkind = 'sines'\n[control]\n")},
     ["run", "s.toml"], ["s.toml", "input", "[control]"]),
    ("control-without-link-output",
     {"s.toml": scenario("[sampling]\noutputs = ['motor_angle', 'motor_velocity']\n"
                         "sensor_fault_output = 'none'\n[control]\n")},
     ["run", "s.toml"], ["s.toml", "link_angle", "sampling.outputs"]),
    ("control-bound-without-control", {"s.toml": scenario("[bounds]\ntracking_rmse_rad = 0.1\n")},
     ["run", "s.toml"], ["s.toml", "bounds.tracking_rmse_rad", "[control]"]),
    ("control-ratio-not-compared",
     {"s.toml": scenario("[control]\naccommodate = 'ts'\ncompare = ['none']\n[bounds]\n"
                         "tracking_rmse_ratio = { true = 2.0 }\n")},
     ["run", "s.toml"], ["s.toml", "bounds.tracking_rmse_ratio.true"]),
    ("control-ts-measured-premise",
     {"s.toml": scenario("[observer]\npremise = 'measured'\n[control]\naccommodate = 'ts'\n")},
     ["run", "s.toml"], ["s.toml", "control.accommodate", "premise"]),
    # ------------------------------------------------------------------ --out targets
    ("out-is-a-file", {"s.toml": scenario(), "taken": "mine"},
     ["run", "s.toml", "--out", "taken"], ["--out", "taken"]),
    ("out-holds-foreign-files", {"s.toml": scenario(), "o/notes.txt": "mine"},
     ["run", "s.toml", "--out", "o"], ["--out", "notes.txt"]),
    ("out-folder-named-like-a-recording", {"s.toml": scenario(), "o/x.rrd/keep.txt": "mine"},
     ["run", "s.toml", "--out", "o"], ["--out", "x.rrd"]),
    ("out-fake-summary", {"s.toml": scenario(), "o/summary.json": "[1, 2]"},
     ["run", "s.toml", "--out", "o"], ["--out", "summary.json"]),
    ("out-name-too-long", {"s.toml": scenario()}, ["run", "s.toml", "--out", "o" * 240],
     ["--out"]),
    ("out-under-a-file", {"s.toml": scenario(), "f": "x"}, ["run", "s.toml", "--out", "f/run"],
     ["--out"]),
    # ------------------------------------------------------------------- sweep files
    ("sweep-unknown-path", {"short.toml": scenario(), "w.toml": SWEEP +
                            "[vary]\n'observer.beeta' = [0.9]\n"}, ["sweep", "w.toml"],
     ["w.toml", "observer.beeta"]),
    ("sweep-empty-list", {"short.toml": scenario(), "w.toml": SWEEP + "[vary]\nseed = []\n"},
     ["sweep", "w.toml"], ["w.toml", "seed"]),
    ("sweep-zero-samples", {"short.toml": scenario(), "w.toml": SWEEP +
                            "[sample]\nmembers = 0\n'observer.beta' = {low = 0.9, high = 0.95}\n"},
     ["sweep", "w.toml"], ["w.toml", "members"]),
    ("sweep-rejected-value", {"short.toml": scenario(), "w.toml": SWEEP +
                              "[vary]\n'observer.beta' = [0.9, 1.5]\n"}, ["sweep", "w.toml"],
     ["w.toml", "observer.beta"]),
    ("sweep-workers-zero", {"short.toml": scenario(), "w.toml": SWEEP + "[vary]\nseed = [0]\n"},
     ["sweep", "w.toml", "--workers", "0"], ["--workers"]),
]


def _snapshot(root: Path) -> dict[str, str]:
    """Every path under ``root`` with a digest of its content (directories: 'dir')."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _write(root: Path, files: dict[str, str | bytes]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)


def test_the_corpus_is_large_and_every_id_is_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) >= 60 and len(set(ids)) == len(ids)


@pytest.mark.parametrize(("files", "argv", "needles"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_changes(tmp_path, monkeypatch, capsys,
                                                          files, argv, needles):
    assert_one_line_exit_2(tmp_path, monkeypatch, capsys, files, argv, needles)


def assert_one_line_exit_2(tmp_path, monkeypatch, capsys, files, argv, needles) -> None:
    """``testbed argv`` over ``files`` written in ``tmp_path``: exit 2, one line on stderr
    holding every needle, no traceback, nothing written (the test of every corpus)."""
    _write(tmp_path, files)
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse exits itself, with our one-line message
        rc = exc.code
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert rc == 2, (rc, captured.err)
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert _snapshot(tmp_path) == before
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
