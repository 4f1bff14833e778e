"""Every scenario file loads through the one loader; bad fields give one clear line."""

from pathlib import Path

import pytest

from testbed.scenario import ScenarioError, list_scenarios, load_scenario

SCENARIOS = list_scenarios()


def test_there_are_scenarios_and_paper_is_default():
    names = {p.stem for p in SCENARIOS}
    assert {"paper", "actuator_only", "sensor_only", "noisy_sensors", "large_swing",
            "drift_fault", "stuck_sensor"} <= names
    assert load_scenario().name == "paper"


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_validates(path):
    s = load_scenario(path)
    assert s.name == path.stem, "a scenario's name must match its file name (default out dir)"
    assert s.mjcf_path().is_file()
    assert s.expect in ("pass", "fail")
    if s.expect == "fail":
        assert s.expect_reason, "a scenario that expects failure must say why"


def test_paper_scenario_carries_the_papers_claim():
    s = load_scenario("paper")
    assert s.sampling.sample_time_s == 0.012
    assert s.bounds.settle_time_s == 0.3 and s.bounds.band_rel == 0.05
    assert s.sampling.sensor_fault_output == "link_angle"
    # the actuator and sensor faults overlap exactly during [20, 30] and [50, 60] s
    act = [(f.start_s, f.end_s) for f in s.faults if f.channel == "actuator"]
    sen = [(f.start_s, f.end_s) for f in s.faults if f.channel == "sensor"]
    overlaps = [(max(a0, b0), min(a1, b1)) for a0, a1 in act for b0, b1 in sen
                if max(a0, b0) < min(a1, b1)]
    assert overlaps == [(20.0, 30.0), (50.0, 60.0)]


def _write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "bad.toml"
    mjcf = Path(__file__).resolve().parents[1] / "mjcf" / "flexible_joint_robot.xml"
    plant = f'[plant]\nmjcf = "{mjcf}"\n'
    if body.startswith("[plant."):
        path.write_text(f'name = "bad"\n{plant}{body}')
    elif body.startswith("horizon_s"):
        path.write_text(f'name = "bad"\n{body}{plant}')
    else:
        path.write_text(f'name = "bad"\n{plant}{body}')
    return path


@pytest.mark.parametrize("name", ["..", "a/b", "", "../x", ".hidden"])
def test_scenario_name_must_be_a_plain_name(tmp_path, name):
    path = tmp_path / "n.toml"
    path.write_text(f'name = "{name}"\n')
    with pytest.raises(ScenarioError, match="name"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("body", "field", "problem"),
    [
        ("[observer]\nbeta = 1.5\n", "observer.beta", "less than 1"),
        ("[observer]\nmethod = \"magic\"\n", "observer.method", "'separation' or 'kalman_gains'"),
        ("horizon_s = inf\n", "horizon_s", "finite number"),
        ("[sampling]\nsample_time_s = nan\n", "sampling.sample_time_s", "finite number"),
        ("[[faults]]\nchannel = \"actuator\"\nstart_s = 1\nend_s = 2\nmagnitude = nan\n",
         "faults.0.magnitude", "finite number"),
        ("[plant.initial]\nmotor_angle = nan\n", "plant.initial.motor_angle", "finite number"),
        ("[sampling]\nsensor_fault_output = \"none\"\n[bounds]\nfault_error = { fs = 0.1 }\n",
         "bounds.fault_error.fs", "no fault 'fs'"),
        ("[sampling]\nsample_time_s = 0.0125\n", "sampling.sample_time_s", "whole multiple"),
        ("[sampling]\noutputs = [\"motor_angle\"]\n", "sampling", "not among outputs"),
        ("[[faults]]\nchannel = \"actuator\"\nstart_s = 5\nend_s = 2\nmagnitude = 1\n",
         "faults.0", "must be after start_s"),
        ("[[faults]]\nchannel = \"actuator\"\nkind = \"stuck\"\nstart_s = 1\nend_s = 2\n",
         "faults.0", "stuck fault is a sensor fault"),
        ("[input]\nkind = \"sines\"\namplitudes = [1, 2]\nfrequencies_rad_s = [1]\n",
         "input", "same length"),
        ("[bounds]\nsetle_time_s = 0.3\n", "bounds.setle_time_s", "Extra inputs"),
        ("[bounds]\nfault_error = { fx = 0.1 }\n", "bounds.fault_error", "unknown fault"),
    ],
)
def test_bad_fields_name_file_field_and_problem(tmp_path, body, field, problem):
    path = _write(tmp_path, body)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(path))
    assert field in msg and problem in msg


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "x.toml"
    bad.write_text("name = \n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_missing_mjcf_is_named(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('name = "m"\n[plant]\nmjcf = "missing.xml"\n')
    with pytest.raises(ScenarioError, match=r"plant\.mjcf: no such file"):
        load_scenario(path)


def test_overrides_merge_into_sections():
    s = load_scenario("paper", observer={"beta": 0.8}, horizon_s=70.0)
    assert s.observer.beta == 0.8 and s.observer.method == "decay" and s.horizon_s == 70.0
    with pytest.raises(ScenarioError, match="after the last sample"):
        load_scenario("paper", horizon_s=5.0)
