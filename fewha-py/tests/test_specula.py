"""fewha inside SPECULA 1.1.0 (``fewha.specula``): the conversions, the conventions checked
through SPECULA's own sensor and mirror, the calibration check on static aberrations, and a
short closed loop of ``examples/specula/ltao_8m.yml`` against SPECULA's own reconstructor.

The simulation tests run SPECULA on the CPU (about two minutes in all on two cores)."""

from __future__ import annotations

import math
import os
import types

import numpy as np
import pytest
import yaml

# `cargo xtask python` installs the extra and sets FEWHA_REQUIRE_HOSTS: there, a missing
# SPECULA is a failure, not a skip.
if not os.environ.get("FEWHA_REQUIRE_HOSTS"):
    pytest.importorskip("specula")

from fewha import specula as fs  # noqa: E402
from fewha.hosts import ARCSEC  # noqa: E402
from fewha.specula import convert  # noqa: E402

EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "specula")
LTAO = os.path.abspath(os.path.join(EXAMPLES, "ltao_8m.yml"))
LTAO_FEWHA = os.path.abspath(os.path.join(EXAMPLES, "ltao_8m_fewha.yml"))
DETECTORS = ["ccd_lgs1", "ccd_lgs2", "ccd_lgs3", "ccd_ngs"]


def _subapdata(display_map, n):
    return types.SimpleNamespace(display_map=np.asarray(display_map), nx=n, ny=n)


# --- conversions ------------------------------------------------------------------------


def test_display_map_is_row_col_of_each_slope():
    # ShSubapCalibrator's order is column-major: columns outside, rows inside.
    n = 3
    cells = [(r, c) for c in range(n) for r in range(n) if (r, c) != (0, 0)]
    data = _subapdata([r * n + c for r, c in cells], n)
    rows, cols = convert.subaperture_positions(data)
    assert list(zip(rows, cols)) == cells
    mask = convert.valid_mask(data)
    assert mask.shape == (n, n) and not mask[0, 0] and mask.sum() == len(cells)
    assert list(convert.slope_order(data)) == [r * n + c for r, c in cells]


@pytest.mark.parametrize(
    "display_map, n, message",
    [([0, 0, 1], 2, "twice"), ([0, 4], 2, "lie in"), ([-1], 2, "lie in")],
)
def test_display_map_errors_name_the_values(display_map, n, message):
    with pytest.raises(ValueError, match=message):
        convert.valid_mask(_subapdata(display_map, n))
    with pytest.raises(ValueError, match="square"):
        convert.valid_mask(types.SimpleNamespace(display_map=np.array([0]), nx=2, ny=3))


@pytest.mark.parametrize("interleave", [False, True])
def test_slopes_round_trip_and_layout(interleave):
    rng = np.random.default_rng(3)
    lgs = _subapdata([2, 5, 1, 7, 4], 3)   # not row-major on purpose
    ngs = _subapdata([0], 1)
    orders = [convert.slope_order(lgs), convert.slope_order(ngs)]
    sizes, scales = [3, 1], [2.0, -0.5]
    specula_slopes = rng.normal(size=2 * 5 + 2)
    inter = [interleave, interleave]
    out = convert.slopes_to_fewha(specula_slopes, orders, sizes, scales, inter)
    assert out.dtype == np.float32 and out.size == 2 * 9 + 2
    k = 5
    sx = specula_slopes[0:2 * k:2] if interleave else specula_slopes[:k]
    sy = specula_slopes[1:2 * k:2] if interleave else specula_slopes[k:2 * k]
    # Slope j of SPECULA's order lands on its display_map cell, x block then y block.
    for j, cell in enumerate([2, 5, 1, 7, 4]):
        assert out[cell] == pytest.approx(2.0 * sx[j], rel=1e-6)
        assert out[9 + cell] == pytest.approx(2.0 * sy[j], rel=1e-6)
    unmeasured = [c for c in range(9) if c not in (2, 5, 1, 7, 4)]
    assert np.all(out[unmeasured] == 0) and np.all(out[[9 + c for c in unmeasured]] == 0)
    assert out[18] == pytest.approx(-0.5 * specula_slopes[10], rel=1e-6)
    back = convert.slopes_from_fewha(out, orders, sizes, scales, inter)
    np.testing.assert_allclose(back, specula_slopes, rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="13 slopes"):
        convert.slopes_to_fewha(np.zeros(13), orders, sizes, scales, inter)
    with pytest.raises(ValueError, match="19 values"):
        convert.slopes_from_fewha(np.zeros(19), orders, sizes, scales, inter)


def test_nominal_scale_direction_and_seeing():
    # 1.0 = a spot shift of subap_npx / 2 pixels across the subaperture.
    assert convert.nm_per_unit(8, 0.4, 1.0) == pytest.approx(4 * 0.4 * ARCSEC * 1e9)
    with pytest.raises(ValueError, match="-0.4"):
        convert.nm_per_unit(8, -0.4, 1.0)
    src = types.SimpleNamespace(polar_coordinates=[10.0, 90.0])
    assert convert.direction(src) == pytest.approx((0.0, 10.0), abs=1e-12)
    src.polar_coordinates = [5.0, 180.0]
    assert convert.direction(src) == pytest.approx((-5.0, 0.0), abs=1e-12)
    assert convert.r0_from_seeing(0.629) == pytest.approx(0.16, rel=2e-3)
    with pytest.raises(ValueError, match="0.0"):
        convert.r0_from_seeing(0.0)
    np.testing.assert_allclose(convert.pixel_coordinates(4, 0.5), [-0.75, -0.25, 0.25, 0.75])


def test_zonal_grid_from_specula_ifunc():
    fs.init()
    from specula.data_objects.ifunc import IFunc

    square = IFunc(type_str="zonal", n_act=9, circ_geom=False, npixels=64, obsratio=0.1375)
    n, pitch = convert.zonal_grid(square, 0.125)
    assert n == 9 and pitch == pytest.approx(63 / 8 * 0.125)
    shapes, x, y = convert.influence_on_grid(square, 0.125, sign=-1)
    # Actuator (row 4, col 6) peaks at x = +2 pitches, y = 0: row-major, row along y.
    peak = int(np.argmax(shapes[4 * 9 + 6]))
    assert x[peak] == pytest.approx(2 * pitch, abs=0.07) and y[peak] == pytest.approx(0, abs=0.07)
    # sign -1: a unit command removes +ifunc (1 at its actuator, up to the pixel sampling)
    assert 0.95 < shapes.max() <= 1.0 + 1e-3
    flipped, _, _ = convert.influence_on_grid(square, 0.125, sign=1)
    np.testing.assert_array_equal(flipped, -shapes)
    ring = IFunc(type_str="zonal", n_act=5, circ_geom=True, npixels=32)
    with pytest.raises(ValueError, match="square zonal"):
        convert.zonal_grid(ring, 0.125)


def test_fixed_multi_im_calibrator_declares_its_list():
    fs.init()
    from specula.processing_objects.multi_im_calibrator import MultiImCalibrator

    from fewha.specula.fixed_multi_im_calibrator import FixedMultiImCalibrator

    assert MultiImCalibrator.output_names()["out_intmat_list"][0] is not list  # the 1.1.0 defect
    assert FixedMultiImCalibrator.output_names()["out_intmat_list"][0] is list


# --- conventions and calibration through SPECULA's own sensor and mirror -----------------


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A calibration tree with the LTAO example's valid subapertures."""
    path = str(tmp_path_factory.mktemp("specula_ltao"))
    return fs.calibrate(LTAO, root_dir=path, reconstructor=False)


def _static(root, name, extra, files, steps, overrides=None):
    """Runs the LTAO example (``files`` after the main file) on a flat atmosphere plus the
    objects in ``extra``, noiseless; returns the Simul."""
    params = {"seeing_override": {"constant": 1e-4}}  # r0 ~ 1 km: no turbulence to speak of
    params.update({f"{d}_override": {"photon_noise": False, "readout_noise": False} for d in DETECTORS})
    params.update(extra)
    path = os.path.join(root, f"{name}.yml")
    with open(path, "w") as stream:
        yaml.safe_dump(params, stream, sort_keys=False)
    values = {"main.root_dir": root, "main.total_time": round(steps * 0.0025, 9), **(overrides or {})}
    return fs._simulate([LTAO, *files, path], values, "warning")


def _aberration(ifunc, commands):
    """A static aberration: a DM of sign +1 (its layer is +commands @ ifunc nm of
    wavefront) driven by a constant generator, in the common layers."""
    return {
        "aberration_cmd": {"class": "WaveGenerator", "constant": [float(c) for c in commands], "outputs": ["output"]},
        "aberration": {
            "class": "DM", "simul_params_ref": "main", "ifunc_ref": ifunc, "height": 0, "sign": 1,
            "inputs": {"in_command": "aberration_cmd.output"}, "outputs": ["out_layer"],
        },
        "prop_override": {"inputs": {
            "atmo_layer_list": ["atmo.layer_list"],
            "common_layer_list": ["pupilstop", "aberration.out_layer", "dm.out_layer:-1"],
        }},
    }


def _residual(simul):
    """The on-axis wavefront after correction and the aberration alone, on the pupil (nm)."""
    ef = simul.objs["prop"].outputs["out_on_axis_ef"]
    pupil = np.asarray(ef.A) > 0
    return np.asarray(ef.phaseInNm)[pupil], np.asarray(simul.objs["aberration"].layer.phaseInNm)[pupil]


def test_impulse_timing_and_dm_sign(root):
    """A 200 nm command on one actuator, produced at step 0 where the reconstructor sits:
    the propagation sees it at step 2 (dm.out_layer:-1 and the integrator's one-step
    delay: fewha's two-step delay) as a wavefront of -200 nm x the influence function
    (SPECULA's DM sign -1), and so do the sensors' slopes, not before."""
    from specula.processing_objects.sh_slopec import ShSlopec

    extra = {
        "impulse": {"class": "PushPullGenerator", "nmodes": 81, "first_mode": 41, "push_pull_type": "PUSH",
                    "amp": 200.0, "constant_amp": True, "outputs": ["output"]},
        "control_override": {"int_gain": [1.0], "n_modes": [81], "integration": False, "delay": 1,
                             "inputs": {"delta_comm": "impulse.output"}},
        "remove": ["rec"],
    }
    seen = []
    original = ShSlopec.post_trigger

    def record(self):
        original(self)
        if self.name == "slopec_lgs1":
            seen.append(float(np.abs(np.asarray(self.slopes.slopes)).max()))

    ShSlopec.post_trigger = record
    try:
        simul = _static(root, "impulse", extra, [], 3)
    finally:
        ShSlopec.post_trigger = original
    assert seen[0] < 2e-3 and seen[1] < 2e-3, seen
    assert seen[2] > 5 * max(seen[0], seen[1], 1e-4), seen
    ef = simul.objs["prop"].outputs["out_on_axis_ef"]
    phase = np.asarray(ef.phaseInNm)[np.asarray(ef.A) > 0]
    # Step 2 shows actuator 41's poke (row 4, col 5): the DM removes +200 nm x its IF.
    assert phase.min() == pytest.approx(-200.0, rel=0.05)
    assert phase.max() < 20.0


def _closed_on_static(root, name, extra, steps):
    simul = _static(root, name, extra, [LTAO_FEWHA], steps,
                    overrides={"fewha.r0": 0.16, "fewha.alpha_scale": 0.05, "fewha.noise_nm": 2.0})
    return simul, simul.objs["fewha"]


def test_calibration_check_tilt(root):
    """A pure tilt (a Zernike tip of 200 nm RMS) through SPECULA's sensors: fewha's loop
    (the laser stars are tilt-blind, so the natural star carries it) flattens it."""
    extra = {"tilt_ifunc": {"class": "IFunc", "type_str": "zernike", "nmodes": 2, "npixels": 64, "obsratio": 0.1375}}
    extra.update(_aberration("tilt_ifunc", [200.0, 0.0]))
    simul, rec = _closed_on_static(root, "tilt", extra, 30)
    residual, aberration = _residual(simul)
    assert aberration.std() == pytest.approx(200.0, rel=0.02)
    # Sign and axes of SPECULA's slopes: a tilt along numpy axis 1 shows in the x slopes
    # only, positive, at the measured optical gain.
    for check in rec.gain_check:
        assert 0.8 < check["x"] < 1.2 and 0.8 < check["y"] < 1.2
        assert abs(check["cross_x"]) < 0.01 and abs(check["cross_y"]) < 0.01
    rms = float(np.sqrt(np.mean(residual**2)))
    assert rms < 0.05 * 200.0, f"tilt residual {rms:.2f} nm RMS of 200"
    # The sensors' slopes of a flat wavefront, measured with the gains, are the reference:
    # fewha's zero (SPECULA's laser stars read a flat wavefront as about 3 nm of slope).
    assert rec.flat_slopes.shape == (sum(2 * len(o) for o in rec.orders),)
    assert not rec.slope_map.to_fewha(rec.flat_slopes).any()
    assert rec.loop.host_map is not None


def test_calibration_check_poke(root):
    """One actuator of the host DM poked by 100 nm (SPECULA's own thin-plate spline) as a
    static aberration: fewha's commands, through the influence-function fit, flatten it:
    the residual's RMS over the pupil is under 5 % of the poke's amplitude and under 40 % of
    the poke's own RMS; what is left is the bilinear-versus-spline shape difference, whose
    peak stays under 20 % of the amplitude."""
    poke = np.zeros(81)
    poke[3 * 9 + 5] = 100.0
    simul, rec = _closed_on_static(root, "poke", _aberration("dm_ifunc", poke), 30)
    residual, aberration = _residual(simul)
    assert aberration.max() == pytest.approx(100.0, rel=0.05)
    peak = float(np.abs(residual).max())
    rms = float(np.sqrt(np.mean(residual**2)))
    own = float(np.sqrt(np.mean(aberration**2)))
    assert rms < 0.05 * 100.0, f"poke residual {rms:.2f} nm RMS of a 100 nm poke"
    assert rms < 0.4 * own, f"poke residual {rms:.2f} nm RMS, the poke {own:.2f} nm RMS"
    assert peak < 0.2 * 100.0, f"poke residual peak {peak:.2f} nm of 100"
    commands = np.asarray(simul.objs["control"].out_comm.value)
    assert int(np.argmax(commands)) == 3 * 9 + 5 and commands.max() > 80.0


# --- the LTAO example, closed loop ---------------------------------------------------------


@pytest.fixture(scope="module")
def ltao_runs(root):
    steps, settle = 150, 40
    return {
        "fewha": fs.run(LTAO, "fewha", steps=steps, settle=settle, root_dir=root),
        "specula": fs.run(LTAO, "specula", steps=steps, settle=settle, root_dir=root),
        "none": fs.run(LTAO, "none", steps=80, settle=20, root_dir=root),
    }


def test_ltao_fewha_matches_specula_and_corrects(ltao_runs):
    fewha = ltao_runs["fewha"]["strehl"]["psf"]
    own = ltao_runs["specula"]["strehl"]["psf"]
    none = ltao_runs["none"]["strehl"]["psf"]
    assert none < 0.1
    assert own > none + 0.2, (own, none)
    assert fewha > none + 0.25, (fewha, none)
    # fewha's tomography may beat SPECULA's ground-layer MMSE, but must not lose to it.
    assert fewha >= own - 0.05, (fewha, own)


def test_ltao_fewha_diagnostics(ltao_runs):
    info = ltao_runs["fewha"]["fewha"]
    assert info["bad_frames"] == 0
    assert len(info["gains"]) == 4 and all(0.8 < g < 1.2 for g in info["gains"])
    assert all(e < 0.3 for e in info["fit_errors"])
    assert math.isfinite(ltao_runs["fewha"]["step_ms"]) and ltao_runs["fewha"]["step_ms"] > 0
    assert math.isfinite(ltao_runs["specula"]["step_ms"])


def test_run_rejects_bad_arguments():
    with pytest.raises(ValueError, match="'mvm'"):
        fs.run(LTAO, "mvm")
    with pytest.raises(ValueError, match="settle"):
        fs.run(LTAO, "fewha", settle=-1)
