"""``testbed certify`` and ``testbed synth --method meanvalue`` (issue 9): JSON out, exit
codes, the user's own model with stated vertices, and refusals in one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest_helpers import OWN_MODEL

from observer import augmented_model, load_model
from testbed.cli import main


def test_synth_meanvalue_on_the_robot_and_certify_its_gains(tmp_path, capsys):
    assert main(["synth", "paper", "--method", "meanvalue", "--region-rad", "1.0"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["method"] == "meanvalue" and res["feasible"] is True
    gains = tmp_path / "gains.json"
    gains.write_text(json.dumps(res))
    assert main(["certify", "paper", "--gains", str(gains), "--region-rad", "1.0"]) == 0
    cert = json.loads(capsys.readouterr().out)
    assert cert["gains"] == str(gains) and cert["region_rad"] == 1.0
    on_region = cert["decay_on_region"]
    # designed for decay 0.9 on |thl| <= 1: certified there at 0.9 or better (bisection 1e-3)
    assert on_region["certified"] and on_region["decay"] <= 0.9 + 1e-3
    assert cert["region_at_beta"]["region"] >= 1.0 - 1e-3
    assert cert["region_any_decay"]["region"] >= cert["region_at_beta"]["region"]


def test_certify_refuses_bad_gains_and_regions_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"gains": [[1.0, 2.0]]}))
    assert main(["certify", "paper", "--gains", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--gains" in err and "shape" in err
    assert main(["certify", "paper", "--region-rad", "4"]) == 2
    assert "--region-rad" in capsys.readouterr().err  # the flag is named, not the file
    assert main(["synth", "paper_zoh", "--method", "meanvalue"]) == 2
    assert "euler" in capsys.readouterr().err


def test_meanvalue_on_a_users_model_needs_stated_vertices(tmp_path, capsys):
    path = tmp_path / "own.toml"
    path.write_text(OWN_MODEL)
    assert main(["synth", "--model", str(path), "--method", "meanvalue"]) == 2
    assert "mean_value_vertices" in capsys.readouterr().err
    # the rules themselves as the vertices: the premise-known certificate, common gains
    aug = augmented_model(load_model(path))
    stated = tmp_path / "own_v.toml"
    stated.write_text(OWN_MODEL + f"mean_value_vertices = {aug.Qt.tolist()}\n")
    assert main(["synth", "--model", str(stated), "--method", "meanvalue", "--beta",
                 "0.95"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["feasible"] and res["n_blocks"] == 2 * aug.q  # (v, j), Tt common: h dropped
    W = np.array(res["gains"])
    radii = [max(abs(np.linalg.eigvals(V - W[j] @ aug.Tt[0]))) for V in aug.Qt
             for j in range(aug.q)]
    assert max(radii) < 0.95


@pytest.mark.parametrize("region", [math.pi / 2])
def test_certify_default_design_reports_every_search(capsys, region):
    assert main(["certify", "paper"]) == 0
    cert = json.loads(capsys.readouterr().out)
    assert cert["region_rad"] == pytest.approx(region)
    for key in ("decay_on_region", "region_at_beta", "region_any_decay"):
        assert cert[key]["certified"] is True and cert[key]["n_solves"] >= 1


def test_synth_designs_on_the_scenario_s_region_like_run(capsys):
    """meanvalue_swing designs on its own region_rad (1.8 rad): synth prints the gains that
    testbed run uses, not gains for a default region."""
    from testbed.run.build import build, design_observer
    from testbed.scenario import load_scenario

    assert main(["synth", "meanvalue_swing"]) == 0
    printed = json.loads(capsys.readouterr().out)
    scenario = load_scenario("meanvalue_swing")
    assert scenario.observer.region_rad == 1.8
    used = design_observer(scenario, build(scenario).model)
    assert printed["gains"] == used.gains.tolist()


def test_synth_reads_a_users_model_file_once(tmp_path, capsys, monkeypatch):
    import observer.io as io

    path = tmp_path / "own.toml"
    path.write_text(OWN_MODEL)
    aug = augmented_model(load_model(path))
    path.write_text(OWN_MODEL + f"mean_value_vertices = {aug.Qt.tolist()}\n")
    reads, read = [], io._read_mapping
    monkeypatch.setattr(io, "_read_mapping", lambda p: reads.append(p) or read(p))
    assert main(["synth", "--model", str(path), "--method", "meanvalue", "--beta",
                 "0.95", "--no-cache"]) == 0
    assert reads == [path] and json.loads(capsys.readouterr().out)["feasible"]
