"""`fewha.simulate` against `fewha simulate`: the same summary for the same seed."""

import json
import subprocess

import numpy as np
import pytest

import fewha


def comparable(summary):
    """The summary without the wall-clock timings, the name and the provenance (its date and
    name differ by nature)."""
    s = dict(summary)
    for key in ("reconstruction_ms", "simulation_ms", "scenario", "telemetry", "provenance"):
        s.pop(key, None)
    return s


def test_simulate_gives_the_cli_summary(tmp_path, fewha_cli):
    scenario = fewha.Scenario.preset("ltao-small")
    result = fewha.simulate(scenario, steps=60, seed=3, progress=False)
    path = tmp_path / "s.toml"
    text = scenario.to_toml().replace("seed = 1\n", "seed = 3\n")
    assert "seed = 3" in text
    path.write_text(text)
    cli = subprocess.run(
        [fewha_cli, "simulate", "--config", str(path), "--steps", "60", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    expected = json.loads(cli.stdout)
    assert comparable(result.summary) == comparable(expected)
    for side in (result.summary, expected):
        provenance = side["provenance"]
        assert provenance["seed"] == 3 and provenance["fewha_version"] and provenance["git_commit"]
        assert provenance["date_utc"].endswith("Z")
    assert result.complete and result.steps_done == 60
    np.testing.assert_array_equal(result.strehl, [p["strehl"] for p in expected["probes"]])


def test_simulate_returns_series_and_telemetry():
    scenario = fewha.Scenario.preset("ltao-small")
    result = fewha.simulate(scenario, steps=40, progress=False)
    every = result.summary["telemetry"]["every"]
    assert result.slopes.shape == (len(result.telemetry_steps), scenario.slope_count)
    assert result.commands.shape == (len(result.telemetry_steps), scenario.command_count)
    assert result.residuals_nm.shape[1] == len(scenario.probes_arcsec)
    assert np.all(result.telemetry_steps % every == 0)
    assert result.rms_series_nm.shape == (len(result.times_s), len(scenario.probes_arcsec))
    assert result.reconstruction_ms.shape == (40,)
    assert 0 < result.strehl[0] <= 1 and result.rms_nm[0] > 0
    # Slopes the reconstructor ignores are NaN in the telemetry.
    offset = 0
    for s in scenario.sensors:
        n = s["subapertures"] ** 2
        x = result.slopes[0, offset : offset + n]
        assert np.all(np.isnan(x[~s["active"].ravel()])) and np.all(np.isfinite(x[s["active"].ravel()]))
        offset += s["slope_count"]


def test_simulate_checks_its_arguments():
    scenario = fewha.Scenario.preset("ltao-small")
    with pytest.raises(ValueError, match="steps"):
        fewha.simulate(scenario, steps=0)
