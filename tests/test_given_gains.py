"""observer.gains = "file.npz": the T-S observer with a user's gains (issue 15 part 3).

The gains are saved from ``testbed synth``'s JSON; a run with them is the run with the
synthesised gains (same estimates), its synthesis says ``given`` and its certificate is
the given-gains certificate of those gains; a file that does not fit is exit 2 naming the
file and the key.
"""

import json

import numpy as np
import pytest

from observer import augmented_model
from observer.certify import certified_decay
from testbed.errors import EXIT_BAD_INPUT, BadInputError
from testbed.robot.certificates import mean_value_vertices
from testbed.scenario import load_scenario

SHORT = {"horizon_s": 6.0, "baselines": [],
         "faults": [{"channel": "actuator", "start_s": 1.0, "end_s": 3.0, "magnitude": 0.3}],
         "bounds": {"steady_after_s": 1.0}}


@pytest.fixture(scope="module")
def synth_gains(tmp_path_factory):
    """The gains ``testbed synth paper`` prints, saved as the npz a user would write."""
    import contextlib
    import io

    from testbed.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["synth", "paper"]) == 0
    gains = np.asarray(json.loads(out.getvalue())["gains"])
    path = tmp_path_factory.mktemp("gains") / "my_gains.npz"
    np.savez(path, gains=gains)
    return path, gains


def _scenario(tmp_path, gains_file, **extra):
    from testbed.scenario import read_scenario_data, resolve_scenario_path, scenario_from_data

    data = read_scenario_data(resolve_scenario_path("paper"))
    data.update(SHORT)
    data["bounds"] = {**data["bounds"], **SHORT["bounds"]}
    data["observer"] = {**data["observer"], "gains": gains_file, **extra}
    return scenario_from_data(data, tmp_path / "s.toml")


def test_a_run_with_the_synthesised_gains_from_a_file_is_the_same_run(tmp_path, synth_gains):
    from testbed.run.pipeline import run_scenario

    path, gains = synth_gains
    (tmp_path / path.name).write_bytes(path.read_bytes())
    given = run_scenario(_scenario(tmp_path, path.name))  # relative to the scenario file
    designed = run_scenario(load_scenario("paper", **SHORT))
    assert given.synthesis.method == "given" and given.synthesis.feasible
    np.testing.assert_array_equal(given.synthesis.gains, gains)
    np.testing.assert_array_equal(given.record.f_est, designed.record.f_est)
    np.testing.assert_array_equal(given.record.z_est, designed.record.z_est)
    assert given.summary.observer.gains == path.name
    # the certificate is the given-gains certificate of those gains on region_rad
    scenario = load_scenario("paper")
    aug = augmented_model(_model(scenario))
    region = scenario.observer.region_rad
    expected = certified_decay(aug, gains, mean_value_vertices(aug, region), region=region,
                               margin=scenario.observer.margin)
    assert given.summary.certificate.certified == expected.certified
    assert given.summary.certificate.decay == pytest.approx(expected.decay, rel=1e-6)


def _model(scenario):
    from testbed.run.build import build

    return build(scenario).model


@pytest.mark.parametrize(("arrays", "message"), [
    ({"W": np.zeros((2, 6, 3))}, r"gains: missing"),
    ({"gains": np.zeros((2, 5, 3))}, r"gains: expected shape \(2, 6, 3\)"),
    ({"gains": np.full((2, 6, 3), np.nan)}, r"gains: NaN or inf"),
    ({"gains": np.zeros((2, 6, 3)), "P": np.eye(6)}, r"P: unknown key"),
])
def test_a_gains_file_that_does_not_fit_is_named(tmp_path, arrays, message):
    from testbed.run.build import build

    np.savez(tmp_path / "g.npz", **arrays)
    with pytest.raises(BadInputError, match=r"s\.toml: observer\.gains: .*g\.npz: " + message):
        build(_scenario(tmp_path, "g.npz"))


def test_cli_exit_2_on_a_missing_gains_file(tmp_path, capsys):
    from testbed.cli import main

    path = tmp_path / "s.toml"
    path.write_text('name = "x"\nhorizon_s = 2.0\n[observer]\ngains = "nothere.npz"\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) \
        == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "observer.gains" in err and "nothere.npz" in err
    assert not (tmp_path / "out").exists()
