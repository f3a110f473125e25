"""The Python API: scenario geometry, step results, state and layers, bad input."""

import os
import subprocess
import threading
import time
import warnings

import numpy as np
import pytest

import fewha


@pytest.fixture(scope="module")
def ltao():
    return fewha.Scenario.preset("ltao-small")


def test_presets_and_scenario_sources(tmp_path, ltao):
    names = [n for n, _ in fewha.presets()]
    assert "maory" in names and "ltao-small" in names
    text = ltao.to_toml()
    assert fewha.Scenario.from_toml(text).slope_count == ltao.slope_count
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert fewha.Scenario(str(path)).command_count == ltao.command_count
    assert fewha.Scenario("ltao-small").name == "ltao-small"


def test_a_scenario_from_python_values(ltao):
    values = ltao.to_dict()
    assert fewha.Scenario.from_dict(values).to_toml() == ltao.to_toml()
    # numpy values are taken as the numbers they hold.
    values["wfs"][0]["direction_arcsec"] = np.array(values["wfs"][0]["direction_arcsec"])
    values["control"]["gain"] = np.float32(0.5)
    assert fewha.Scenario.from_dict(values).to_toml() == ltao.to_toml()
    # Without "simulation": the reconstructor alone, with the default simulation settings.
    del values["simulation"]
    alone = fewha.Scenario.from_dict(values)
    assert alone.slope_count == ltao.slope_count and alone.steps == 300
    # Checked as a file is: the key, the value, the range.
    values["control"]["gain"] = 1.5
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.from_dict(values)
    assert e.value.field == "control.gain"
    values["control"]["gain"] = 0.5
    values["control"]["colour"] = "red"
    with pytest.raises(fewha.ConfigurationError, match="colour"):
        fewha.Scenario.from_dict(values)
    with pytest.raises(ValueError, match="values"):
        fewha.Scenario.from_dict({"telescope": object()})


def test_a_given_valid_subaperture_mask(ltao):
    values = ltao.to_dict()
    active = ltao.sensors[0]["active"].copy()
    row, col = np.argwhere(active)[0]
    active[row, col] = False
    values["wfs"][0]["active"] = active  # a numpy bool array, as a host simulator has it
    given = fewha.Scenario.from_dict(values)
    np.testing.assert_array_equal(given.sensors[0]["active"], active)
    # The other sensors keep the pupil's; the file writes every sensor's rows.
    np.testing.assert_array_equal(given.sensors[1]["active"], ltao.sensors[1]["active"])
    assert fewha.Scenario.from_toml(given.to_toml()).to_toml() == given.to_toml()
    # The dropped subaperture's slopes are never read: NaN there is a good frame.
    r = fewha.Reconstructor(given)
    frame = fewha.reference_sequence(given.slope_count, 1)[0]
    n = active.shape[0]
    frame[row * n + col] = np.nan
    frame[n * n + row * n + col] = np.nan
    assert r.step(frame).good
    values["wfs"][0]["active"] = np.zeros((n, n), bool)
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.from_dict(values)
    assert e.value.field == "wfs[1].active"


def test_the_forward_model_of_the_mirrors(ltao):
    r = fewha.Reconstructor(ltao)
    (dm,) = ltao.mirrors
    n = dm["actuators"]
    # A tilt of 100 nm per metre along x: every active subaperture of every sensor (the
    # mirror is at the ground: no cone compression) measures 100 nm/m x d in x, 0 in y.
    x = np.tile(dm["x_m"], (n, 1))  # row-major, x along the row
    slopes = r.mirror_slopes((100.0 * x).ravel())
    assert slopes.dtype == np.float32 and slopes.shape == (ltao.slope_count,)
    for sensor in ltao.sensors:
        o, ns = sensor["slope_offset"], sensor["subapertures"]
        active = sensor["active"].ravel()
        sx, sy = slopes[o : o + ns * ns], slopes[o + ns * ns : o + 2 * ns * ns]
        d = ltao.diameter / ns
        np.testing.assert_allclose(sx[active], 100.0 * d, rtol=1e-5)
        np.testing.assert_allclose(sy[active], 0.0, atol=1e-3)
        assert not np.any(sx[~active]) and not np.any(sy[~active])
    # The interaction matrix: one column per actuator, the model's slopes of a 1 nm poke.
    matrix = r.interaction_matrix(0)
    assert matrix.shape == (ltao.slope_count, n * n)
    np.testing.assert_allclose(matrix @ (100.0 * x).ravel(), slopes, rtol=1e-4, atol=1e-2)
    poke = np.zeros(n * n)
    poke[n * n // 2] = 1.0
    np.testing.assert_array_equal(matrix[:, n * n // 2], r.mirror_slopes(poke))
    with pytest.raises(ValueError, match="commands"):
        r.mirror_slopes(np.zeros(3))
    with pytest.raises(ValueError, match="commands"):
        r.mirror_slopes(np.full(n * n, np.nan))
    with pytest.raises(ValueError, match="mirror"):
        r.interaction_matrix(1)


def test_geometry(ltao):
    sensors = ltao.sensors
    assert len(sensors) == 5
    assert sum(s["slope_count"] for s in sensors) == ltao.slope_count
    first = sensors[0]
    assert first["kind"] == "laser" and first["height_m"] == 90000.0
    assert first["active"].shape == (16, 16) and first["active"].dtype == bool
    assert 0 < first["active"].sum() < 256
    assert sensors[-1]["kind"] == "natural" and sensors[-1]["height_m"] is None
    assert [s["slope_offset"] for s in sensors] == list(np.cumsum([0] + [s["slope_count"] for s in sensors[:-1]]))
    (dm,) = ltao.mirrors
    assert dm["command_count"] == ltao.command_count == 17 * 17
    np.testing.assert_allclose(dm["x_m"], (np.arange(17) - 8) * 0.5)
    assert [l["size"] for l in ltao.layers] == [32, 32, 32]
    assert ltao.probes_arcsec.shape[1] == 2


def test_the_simulation_settings_are_the_files_table(ltao):
    sim = ltao.simulation
    assert sim["steps"] == ltao.steps and sim["loop_rate"] == ltao.loop_rate_hz
    assert sim["probes_arcsec"] == ltao.probes_arcsec.tolist()
    # In the file's units, as the file writes them.
    assert sim["wavelengths_um"] == [2.2] and sim["lgs_jitter_arcsec"] == 0.1
    assert [l["wind_direction_deg"] for l in sim["atmosphere"]["layers"]] == [0.0, 137.507764, 275.015528]
    assert "elongated_spots" not in sim
    spots = fewha.Scenario.preset("maory-elongated").simulation["elongated_spots"]
    assert spots == {"launch_radius": 22.0, "sodium_thickness": 10000.0, "spot_size_arcsec": 1.1}
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        return
    assert sim == tomllib.loads(ltao.to_toml())["simulation"]


def test_step_result_and_state(ltao):
    r = fewha.Reconstructor(ltao)
    frame = fewha.reference_sequence(ltao.slope_count, 1)[0]
    result = r.step(frame)
    assert result.good and result.frame == "good" and result.kind is None
    assert result.iterations == 4 and np.isfinite(result.residual_norm)
    assert result.commands.dtype == np.float32 and result.commands.shape == (ltao.command_count,)
    assert result.mirrors[0].shape == (17, 17)
    np.testing.assert_array_equal(result.mirrors[0].ravel(), result.commands)
    np.testing.assert_array_equal(r.commands, result.commands)
    state = r.state
    assert set(state) == {"coefficients", "residual", "rhs", "commands", "previous_commands"}
    assert state["coefficients"].size == 3 * 32 * 32
    layers = r.layers()
    assert len(layers) == 3 and layers[0]["phase"].shape == (32, 32)
    np.testing.assert_allclose(r.layers(unit="m")[1]["phase"], layers[1]["phase"] * 1e-9)
    # The layer pistons are removed (docs/design.md §3.10).
    assert abs(layers[0]["phase"].mean()) < 1e-3 * np.abs(layers[0]["phase"]).max()


def test_bad_frames_are_statuses_not_exceptions(ltao):
    r = fewha.Reconstructor(ltao)
    good = r.step(fewha.reference_sequence(ltao.slope_count, 1)[0]).commands.copy()
    active = np.flatnonzero(ltao.sensors[1]["active"].ravel())
    frame = np.zeros(ltao.slope_count, np.float32)
    frame[ltao.sensors[1]["slope_offset"] + active[0]] = np.nan
    bad = r.step(frame)
    assert not bad.good and bad.kind == "NonFiniteSlope" and bad.wfs == 1 and bad.index == active[0]
    assert "sensor 2" in bad.reason
    np.testing.assert_array_equal(bad.commands, good)
    # A NaN where the reconstructor never reads changes nothing.
    inactive = np.flatnonzero(~ltao.sensors[1]["active"].ravel())
    frame[:] = 0
    frame[ltao.sensors[1]["slope_offset"] + inactive[0]] = np.nan
    assert r.step(frame).good
    huge = np.full(ltao.slope_count, 3e38, np.float32)
    overflow = r.step(huge)
    assert not overflow.good and overflow.kind in ("Breakdown", "NonFiniteCommand")


def test_bad_arguments_raise_value_errors(ltao):
    r = fewha.Reconstructor(ltao)
    with pytest.raises(ValueError, match="slopes: 3 values"):
        r.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="slopes: shape"):
        r.step(np.zeros((2, ltao.slope_count), np.float32))
    with pytest.raises(ValueError, match="slopes: dtype"):
        r.step(np.array(["x"] * ltao.slope_count))
    with pytest.raises(ValueError, match="slopes"):
        r.step("not slopes")
    with pytest.raises(ValueError, match="executor"):
        fewha.Reconstructor(ltao, executor="quantum")
    with pytest.raises(ValueError, match="threads"):
        fewha.Reconstructor(ltao, executor="threads", threads=0)
    with pytest.raises(ValueError, match="unit"):
        r.layers(unit="furlong")


def test_configuration_errors_name_the_field(ltao):
    text = ltao.to_toml()
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.from_toml(text.replace("gain = 0.5", "gain = 2.0"))
    assert e.value.field == "control.gain"
    assert isinstance(e.value, ValueError)
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.from_toml(text.replace("r0 = 0.157\nouter_scale", "r0 = -0.157\nouter_scale"))
    assert e.value.field == "simulation.atmosphere.r0"
    with pytest.raises(fewha.ConfigurationError, match="line"):
        fewha.Scenario.from_toml("not = [toml")
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.preset("no-such-preset")
    assert e.value.field == "preset"
    with pytest.raises(OSError):
        fewha.Scenario.from_file("/no/such/file.toml")


def test_float64_is_converted_with_a_warning(ltao):
    r = fewha.Reconstructor(ltao)
    frame = fewha.reference_sequence(ltao.slope_count, 1)[0]
    with pytest.warns(UserWarning, match="float64"):
        a = r.step(frame.astype(np.float64))
    assert not a.borrowed
    r.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = r.step(frame.astype(np.float64), convert=True)
        c_list = r.step(list(map(float, frame)), convert=True)
    np.testing.assert_array_equal(a.commands, b.commands)
    assert c_list.good


def test_contiguous_float32_is_not_copied(ltao):
    r = fewha.Reconstructor(ltao)
    frame = fewha.reference_sequence(ltao.slope_count, 1)[0]
    assert frame.flags["C_CONTIGUOUS"]
    result = r.step(frame)
    # The step read the caller's own memory.
    assert result.borrowed and result.slopes_address == frame.ctypes.data
    strided = np.zeros(2 * ltao.slope_count, np.float32)[::2]
    result = r.step(strided)
    assert not result.borrowed and result.slopes_address != strided.ctypes.data
    as_float64 = frame.astype(np.float64)
    result = r.step(as_float64, convert=True)
    assert not result.borrowed and result.slopes_address != as_float64.ctypes.data
    assert result.compute_ms > 0


def test_the_gil_is_released_during_a_step():
    scenario = fewha.Scenario.preset("maory")
    r = fewha.Reconstructor(scenario)
    frame = fewha.reference_sequence(scenario.slope_count, 1)[0]
    r.step(frame)
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())

    counter = threading.Thread(target=count)
    counter.start()
    try:
        start = time.perf_counter()
        for _ in range(5):
            r.step(frame)
        end = time.perf_counter()
    finally:
        stop.set()
        counter.join()
    during = [t for t in ticks if start <= t <= end]
    # Without the GIL released, the counting thread would get only the interpreter's switch
    # interval between steps; with it, it runs throughout the steps.
    assert len(during) > 1000, f"{len(during)} ticks during {end - start:.3f} s of steps"


def test_scenario_files_that_never_end_or_exceed_the_bound_are_refused(tmp_path, ltao):
    """Issue 30, class 4: `Scenario.from_file` and `Scenario(path)` read at most 4 MiB.

    A device or a FIFO fed forever is read to the bound and refused naming it, a regular file
    over it by its size (unread); a FIFO that ends is read like a file, a directory is an
    OSError. The refusals are ConfigurationError (a ValueError), as for other bad content.
    """
    bound = "more than 4 MiB: not a scenario file"
    for device in ["/dev/zero", "/dev/urandom"]:
        with pytest.raises(fewha.ConfigurationError) as e:
            fewha.Scenario.from_file(device)
        assert str(e.value) == f"{device}: {bound}"
        with pytest.raises(fewha.ConfigurationError) as e:
            fewha.Scenario(device)
        assert str(e.value) == f"{device}: {bound}"

    over = tmp_path / "over.toml"
    with open(over, "wb") as f:
        f.truncate((4 << 20) + 1)
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.from_file(over)
    assert str(e.value) == f"{over}: 4194305 bytes, {bound}"

    def fed(name, command):
        """A FIFO with `command` writing into it: a process of its own, since the reader holds
        the GIL while it waits in open() for a writer."""
        fifo = tmp_path / name
        os.mkfifo(fifo)
        writer = subprocess.Popen(["sh", "-c", f'exec {command} > "$0"', str(fifo)], stderr=subprocess.DEVNULL)
        return fifo, writer

    fifo, writer = fed("endless.toml", "yes '# an endless comment'")
    try:
        with pytest.raises(fewha.ConfigurationError) as e:
            fewha.Scenario.from_file(fifo)
        assert str(e.value) == f"{fifo}: {bound}"
    finally:
        writer.kill()
        writer.wait()

    source = tmp_path / "source.toml"
    source.write_text(ltao.to_toml())
    fifo, writer = fed("piped.toml", f"cat '{source}'")
    try:
        assert fewha.Scenario.from_file(fifo).slope_count == ltao.slope_count
    finally:
        writer.kill()
        writer.wait()

    with pytest.raises(OSError):
        fewha.Scenario.from_file(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["endless.toml", "over.toml", "piped.toml", "source.toml"]
