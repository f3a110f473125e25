"""fewha inside soapy (``fewha.soapy``): the conversions of slopes and commands, the sensors'
gains and the mirrors' fits, the calibration check through soapy's own sensor and mirrors,
and a short closed loop of the 8 m LTAO example against soapy's own MVM.

Skipped where soapy is not installed (``pip install "./fewha-py[soapy]"``), except under
``FEWHA_REQUIRE_HOSTS`` (the python step of ``cargo xtask test`` installs it and sets it)."""

import os
from pathlib import Path

import numpy as np
import pytest

# `cargo xtask python` installs the extra and sets FEWHA_REQUIRE_HOSTS: there, a missing
# soapy is a failure, not a skip.
if not os.environ.get("FEWHA_REQUIRE_HOSTS"):
    pytest.importorskip("soapy")
import fewha.soapy as fs  # noqa: E402

LTAO = str(Path(__file__).resolve().parents[2] / "examples" / "soapy" / "ltao_8m.yaml")


@pytest.fixture(scope="module")
def sim():
    return fs.build(LTAO)


def test_slopes_are_scattered_onto_fewhas_grid_in_order():
    mask = np.array([[0, 1, 1], [1, 1, 0], [0, 0, 1]], bool)
    second = np.ones((1, 1), bool)
    k = int(mask.sum())
    # soapy: axis-1 pixels of the valid subapertures (row-major), then axis-0 ones.
    soapy = np.concatenate([np.arange(k), 100 + np.arange(k), [7.0], [-3.0]]).astype(float)
    out = fs.slopes_to_fewha(soapy, [mask, second], [2.0, -1.0])
    assert out.dtype == np.float32 and out.shape == (2 * 9 + 2,)
    x, y = out[:9].reshape(3, 3), out[9:18].reshape(3, 3)
    rows, cols = np.nonzero(mask)
    np.testing.assert_array_equal(x[rows, cols], 2.0 * np.arange(k))
    np.testing.assert_array_equal(y[rows, cols], 2.0 * (100 + np.arange(k)))
    assert not x[~mask].any() and not y[~mask].any()
    np.testing.assert_array_equal(out[18:], [-7.0, 3.0])
    np.testing.assert_allclose(fs.slopes_from_fewha(out, [mask, second], [2.0, -1.0]), soapy)
    with pytest.raises(ValueError, match="valid subapertures"):
        fs.slopes_to_fewha(soapy[:-1], [mask, second], [2.0, -1.0])


def test_the_scenario_is_soapys_geometry(sim):
    recon = sim.recon
    scenario = recon.scenario
    assert scenario.diameter == 8.0 and abs(scenario.obstruction - 1.1 / 8.0) < 1e-6
    for g, sensor in enumerate(scenario.sensors):
        wfs = recon.wfss[g]
        np.testing.assert_array_equal(sensor["active"], fs.valid_mask(wfs))
        assert sensor["active"].sum() == wfs.n_subaps
        # GSPosition[0] is along axis 0: fewha's y.
        assert sensor["direction_arcsec"] == pytest.approx(tuple(wfs.config.GSPosition[::-1]), abs=1e-5)
        assert (sensor["height_m"] or 0.0) == float(wfs.config.GSHeight)
    (dm,) = scenario.mirrors
    n, pitch = fs.mirror_grid(recon.dms[1], sim.config)
    # soapy's 9 x 9 and one ring more (its outer actuators end inside the pupil).
    assert dm["actuators"] == n + 2 and dm["x_m"][1] - dm["x_m"][0] == pytest.approx(pitch)
    assert [l["height_m"] for l in scenario.layers] == [0.0, 5000.0, 10000.0, 15000.0]


def test_a_tilt_through_soapys_sensor_has_fewhas_sign_and_axes(sim):
    recon = sim.recon
    cfg = sim.config
    x = fs.screen_coordinates(cfg)
    size = x.size
    per_metre = 20.0  # nm of OPD per metre
    for axis, tilt in ((0, np.tile(x, (size, 1))), (1, np.tile(x[:, None], (1, size)))):
        correction = np.zeros((recon.n_dms, size, size))
        correction[0] = -per_metre * tilt  # soapy subtracts the correction
        for g in range(len(recon.wfss)):
            wfs = recon.wfss[g]
            raw = np.asarray(wfs.frame(None, phase_correction=correction, iMatFrame=True), float).copy()
            out = fs.slopes_to_fewha(raw, [recon.masks[g]], [recon.scales[g]])
            n2 = recon.masks[g].size
            active = recon.masks[g].ravel()
            d = cfg.tel.telDiam / recon.masks[g].shape[0]
            along, across = (out[:n2], out[n2:]) if axis == 0 else (out[n2:], out[:n2])
            # The sensor's gain was measured: the tilt comes back at its size, within 15 % (the spots are undersampled: the gain depends on the shift).
            np.testing.assert_allclose(np.mean(along[active]), per_metre * d, rtol=0.15)
            assert abs(np.mean(across[active])) < 0.02 * per_metre * d
    # soapy's undersampled spots read about twice the nominal shift (the gains measured).
    assert all(1.5 < g < 4.0 for g in recon.gains)


def test_the_calibration_check_flattens_a_tilt(sim):
    x = fs.screen_coordinates(sim.config)
    size = x.size
    for tilt in (np.tile(x, (size, 1)), np.tile(x[:, None], (1, size))):
        result = fs.calibration_check(sim, 50.0 * tilt)
        assert result["residual"] < 0.05, result["residual"]
        assert result["of_peak"] < 0.02, result["of_peak"]
        # The tip-tilt mirror took it, with soapy's sign (one unit = -1 arcsec x iMatValue).
        assert abs(result["commands"][0]) + abs(result["commands"][1]) > 0.02


def poke_check(sim):
    recon = sim.recon
    dm = recon.dms[1]
    n = int(dm.n_acts)
    k = n // 2 + 1
    poke = np.zeros(n)
    poke[k] = 0.2
    wavefront = np.array(dm.dmFrame(poke), float)
    dm.dmFrame(np.zeros(n))
    result = fs.calibration_check(sim, wavefront)
    commands = result["commands"][recon._offsets[1] : recon._offsets[2]]
    return result, commands[k] / 0.2, np.argmax(commands) == k


def test_a_single_actuator_poke_is_flattened_below_five_percent(sim):
    """A 100 nm single-actuator poke of soapy's Piezo mirror, the calibration check's goal
    under 5 %: the residual's rms is 1.64 % of the poke, its peak 11.5 %, the poked actuator
    comes back at 0.87 (fits refined in slope space, ``mirror_model: slopes``: 1.45 %, peak
    9.6 %). The ground layer's nodes on the subaperture corners (``ground_grid_origin``, the
    default) make it; centred, half a spacing off, each corner is the mean of four nodes and
    the poke stays at 6.05 % (docs/python.md, "The ground layer's grid")."""
    result, height, centred = poke_check(sim)
    assert result["of_peak"] < 0.05, result["of_peak"]
    assert result["peak_residual"] < 0.15, result["peak_residual"]
    assert height > 0.8 and centred
    refined = fs.build(LTAO, {"mirror_model": "slopes"})
    result, height, centred = poke_check(refined)
    assert result["of_peak"] < 0.05, result["of_peak"]
    assert result["peak_residual"] < 0.15, result["peak_residual"]
    assert height > 0.8 and centred
    before, after = refined.recon.loop.fits[0].slope_error
    assert after < 0.4 * before, (before, after)
    offset = fs.build(LTAO, {"ground_grid_origin": "centred"})
    result, height, centred = poke_check(offset)
    assert result["of_peak"] > 0.055, result["of_peak"]
    assert height < 0.8 and centred


def test_fewhas_model_agrees_with_soapys_interaction_matrix(sim):
    comparison = fs.model_versus_host(sim)
    assert comparison["correlation"] > 0.95, comparison
    assert 0.9 < comparison["gain"] < 1.15, comparison


def test_a_short_ltao_loop_is_as_good_as_soapys_mvm():
    steps, settle = 150, 50
    own = fs.run(LTAO, "MVM", steps=steps, settle=settle)
    ours = fs.run(LTAO, "fewha", steps=steps, settle=settle)
    # Uncorrected: the first two frames, before the delay lets any command through.
    none = float(np.mean(ours["instantaneous"][0, :2]))
    print(f"long-exposure H Strehl after {settle} of {steps} frames: soapy MVM {own['strehl'][0]:.3f}, "
          f"fewha {ours['strehl'][0]:.3f}; uncorrected {none:.3f}")
    assert ours["strehl"][0] >= own["strehl"][0] - 0.05
    assert ours["strehl"][0] > 3.0 * none
    assert ours["fewha"]["bad_frames"] == 0


def test_fit_weights_are_one_per_science_camera():
    with pytest.raises(ValueError, match="fit_weights"):
        fs.build(LTAO, {"fit_weights": [1.0, 2.0]})
    with pytest.raises(ValueError, match="fit_weights"):
        fs.build(LTAO, {"fit_weights": [-1.0]})
