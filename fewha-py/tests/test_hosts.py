"""What the host adapters share (``fewha.hosts``), without a host installed: the step inside a
host in one call (``Loop.step_host`` through ``fewha.HostMap``) against the same conversions
done in numpy around ``Reconstructor.step``, its errors, and its bad frames."""

import numpy as np
import pytest

import fewha
from fewha import hosts


def small_loop(seed=0, reference=False):
    """A 2-sensor MCAO scenario with two mirrors, and random fits of the shapes a host gives
    (a tip-tilt mirror beside the first, host commands in a shuffled order); with
    ``reference``, random reference slopes."""
    rng = np.random.default_rng(seed)
    active = np.ones((8, 8), bool)
    active[0, 0] = active[7, 7] = active[0, 7] = False
    sensors = [
        hosts.Sensor((10.0, 0.0), 8, active, height_m=90e3, noise_nm=20.0),
        hosts.Sensor((-5.0, 8.0), 8, active, noise_nm=10.0),
    ]
    mirrors = [hosts.Mirror(0.0, 9, 1.0), hosts.Mirror(8000.0, 7, 1.6)]
    scenario = hosts.scenario(8.0, 0.1, sensors, mirrors, [0.0, 8000.0], [0.7, 0.3], 0.16,
                              science_arcsec=[(0.0, 0.0), (10.0, 0.0)])

    class Fit:
        def __init__(self, rows, cols):
            self.matrix = rng.normal(size=(rows, cols))

    fits = [Fit(83, 81), Fit(49, 49)]  # the first with two tip-tilt rows
    fits[1].matrix[:, [0, 6, 48]] = 0.0  # corner nodes no host shape reaches (left out)
    outputs = 83 + 49 + 5  # and five host actuators fewha does not drive
    placement = rng.permutation(outputs)[: 83 + 49]
    # The host measures each active subaperture, interleaved x y for the second sensor.
    order = np.flatnonzero(active.ravel())
    flat = rng.normal(scale=0.1, size=4 * order.size) if reference else None
    slope_map = hosts.SlopeMap([rng.permutation(order), order], [8, 8], [2.5, -0.5], [False, True], host="test host",
                               reference=flat)
    loop = hosts.Loop(scenario, fits, placement=placement, outputs=outputs, slope_map=slope_map)
    return loop, slope_map, rng


def test_one_call_equals_the_conversions_around_the_step():
    one, slope_map, rng = small_loop()
    two, _, _ = small_loop()
    for _ in range(6):
        host = rng.normal(scale=3.0, size=slope_map.destination.size)
        a = one.step_host(host)
        b = two.step(slope_map.to_fewha(host))
        assert a.dtype == np.float64 and a.shape == (one.outputs,)
        # The fits are stored in 16 bits with a scale per row (HostMap): each host command
        # within half a step of the row's scale times sum |a|, plus float32 rounding.
        commands = two.reconstructor.commands.astype(float)
        bound = np.zeros(one.outputs)
        for matrix, columns, rows in two._blocks:
            x = commands[columns]
            step = np.abs(matrix).max(axis=1) / 32767.0
            bound[rows] = 0.5 * step * np.abs(x).sum() + 1e-5 * (np.abs(matrix) @ np.abs(x))
        assert np.all(np.abs(a - b) <= bound + 1e-12), np.max(np.abs(a - b) / (bound + 1e-30))
        np.testing.assert_array_equal(one.reconstructor.state_vector(), two.reconstructor.state_vector())
    # The host actuators no fit reaches stay 0.
    unused = np.setdiff1d(np.arange(one.outputs), one._blocks[0][2].tolist() + one._blocks[1][2].tolist())
    assert unused.size == 5 and not a[unused].any()
    # The timer holds the Rust step's own time of each call (the adapter adds the call's).
    assert len(one.timer.step_s) == 6 and min(one.timer.step_s) > 0


def test_reference_slopes_are_subtracted_before_the_scale():
    """A host's slopes of a flat wavefront (its reference slopes) are fewha's zero, in numpy
    (SlopeMap) and in the one call (HostMap) alike, bit for bit."""
    one, slope_map, rng = small_loop(reference=True)
    two, _, _ = small_loop(reference=True)
    assert not slope_map.to_fewha(slope_map.reference).any()
    host = rng.normal(size=slope_map.destination.size)
    np.testing.assert_allclose(slope_map.from_fewha(slope_map.to_fewha(host)), host, rtol=1e-6, atol=1e-6)
    for _ in range(3):
        host = rng.normal(size=slope_map.destination.size)
        one.step_host(host)
        two.step(slope_map.to_fewha(host))
        np.testing.assert_array_equal(one.reconstructor.state_vector(), two.reconstructor.state_vector())
    # Without the reference the same slopes give another state.
    three, plain, _ = small_loop()
    three.step_host(host)
    assert not np.array_equal(three.reconstructor.state_vector(), two.reconstructor.state_vector())
    with pytest.raises(ValueError, match="test host: 3 reference slopes for"):
        hosts.SlopeMap([np.arange(4)], [2], [1.0], host="test host", reference=np.zeros(3))
    with pytest.raises(ValueError, match="reference slopes must be finite"):
        hosts.SlopeMap([np.arange(2)], [2], [1.0], reference=[0.0, 0.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="h: 1 values of reference for 2 slopes"):
        fewha.HostMap([0, 1], [1.0, 1.0], 10, [], 0, host="h", reference=[0.0])
    with pytest.raises(ValueError, match="reference 1 is NaN"):
        fewha.HostMap([0, 1], [1.0, 1.0], 10, [], 0, host="h", reference=[0.0, float("nan")])


def test_a_new_map_leaves_no_slope_of_the_old_one():
    """The one call writes only the measured slopes of fewha's vector and zeroes the rest once
    per map: after a map that measures fewer subapertures, the old ones read 0 again, bit
    for bit as numpy's conversion around the step."""
    one, slope_map, rng = small_loop()
    two, _, _ = small_loop()
    host = rng.normal(size=slope_map.destination.size)
    one.step_host(host)
    two.step(slope_map.to_fewha(host))
    every = np.arange(64)
    smaller = hosts.SlopeMap([every[10:40], every[20:50]], [8, 8], [1.5, 2.0], host="test host")
    one.set_slope_map(smaller)
    for _ in range(3):
        host = rng.normal(size=smaller.destination.size)
        one.step_host(host)
        two.step(smaller.to_fewha(host))
        np.testing.assert_array_equal(one.reconstructor.state_vector(), two.reconstructor.state_vector())


def test_a_float32_or_listed_host_vector_is_converted():
    one, slope_map, rng = small_loop()
    two, _, _ = small_loop()
    host = rng.normal(size=slope_map.destination.size)
    np.testing.assert_array_equal(one.step_host(host.astype(np.float32)), two.step_host(host.astype(np.float32).astype(float)))
    one.reset(), two.reset()
    np.testing.assert_array_equal(one.step_host(list(host)), two.step_host(host))


def test_a_bad_frame_holds_the_host_commands():
    loop, slope_map, rng = small_loop()
    first = loop.step_host(rng.normal(size=slope_map.destination.size))
    host = rng.normal(size=slope_map.destination.size)
    host[3] = np.nan
    held = loop.step_host(host)
    np.testing.assert_array_equal(held, first)
    assert loop.bad_frames == 1


def test_wrong_lengths_and_maps_are_named():
    loop, slope_map, _ = small_loop()
    with pytest.raises(ValueError, match="test host: gave 5 slopes"):
        loop.step_host(np.zeros(5))
    other = fewha.Reconstructor(fewha.Scenario.preset("ltao-small"))
    with pytest.raises(ValueError, match="the map was made for"):
        other.step_host(loop.host_map, np.zeros(slope_map.destination.size))
    with pytest.raises(ValueError, match="destination: index"):
        fewha.HostMap([0, 10], [1.0, 1.0], 10, [], 0, host="h")
    with pytest.raises(ValueError, match="scale 1 is NaN"):
        fewha.HostMap([0, 1], [1.0, float("nan")], 10, [], 0, host="h")
    with pytest.raises(ValueError, match="block 1: starts at command 3"):
        fewha.HostMap([0], [1.0], 10, [(np.ones((2, 2)), 0, [0, 1]), (np.ones((2, 2)), 3, [2, 3])], 4, host="h")
    with pytest.raises(ValueError, match="block 0: 1 placements for 2 rows"):
        fewha.HostMap([0], [1.0], 10, [(np.ones((2, 2)), 0, [0])], 4, host="h")
    with pytest.raises(ValueError, match="placement: index 4"):
        fewha.HostMap([0], [1.0], 10, [(np.ones((2, 2)), 0, [0, 4])], 4, host="h")
    with pytest.raises(ValueError, match="the scenario has"):
        loop.set_slope_map(hosts.SlopeMap([np.arange(3)], [4], [1.0]))
    bare = hosts.Loop(loop.scenario, [type("F", (), {"matrix": f[0].astype(float)})() for f in loop._blocks],
                      outputs=loop.outputs, placement=np.concatenate([f[2] for f in loop._blocks]))
    with pytest.raises(RuntimeError, match="slope_map"):
        bare.step_host(np.zeros(slope_map.destination.size))


def test_the_fit_refined_in_slope_space_makes_the_models_slopes():
    rng = np.random.default_rng(3)
    nodes = np.linspace(-2.0, 2.0, 5)
    x, y = [v.ravel() for v in np.meshgrid(np.linspace(-2, 2, 21), np.linspace(-2, 2, 21))]
    # Host shapes: Gaussians on a 4 x 4 grid; host sensor: a random (60, 16) interaction.
    centres = np.linspace(-1.5, 1.5, 4)
    influence = np.array([np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / 0.8) for cy in centres for cx in centres])
    fit = hosts.InfluenceFit(nodes, influence, x, y)
    host = rng.normal(size=(60, 16))
    wanted = rng.normal(size=(16, 25))
    model = host @ wanted  # the slopes fewha's model assumes, reachable by the host's mirror
    fit.refine_in_slopes(host, model, weight=1e-8)
    before, after = fit.slope_error
    assert before > 0.5 and after < 1e-6
    np.testing.assert_allclose(fit.matrix, wanted, atol=1e-5)
    with pytest.raises(ValueError, match="do not fit a map"):
        fit.refine_in_slopes(host[:, :3], model)


def test_the_ground_layer_has_a_node_on_the_axis_by_default():
    """``hosts.scenario`` puts the ground layer's nodes on the subaperture corners (node n / 2
    at 0), the others centred; ``ground_grid_origin="centred"`` keeps the core's default, and
    anything else is a ValueError naming the choices."""
    active = np.ones((8, 8), bool)
    sensors = [hosts.Sensor((10.0, 0.0), 8, active, height_m=90e3, noise_nm=20.0)]
    mirrors = [hosts.Mirror(0.0, 9, 1.0)]

    def layers(**kw):
        return hosts.scenario(8.0, 0.1, sensors, mirrors, [0.0, 8000.0], [0.7, 0.3], 0.16, **kw).layers

    ground, high = layers()
    assert ground["grid_origin"] == "node_on_axis" and high["grid_origin"] == "centred"
    n = ground["size"]
    assert ground["x_m"][n // 2] == 0.0 and ground["x_m"][0] == -(n // 2) * ground["spacing_m"]
    assert high["x_m"][0] == -(n - 1) / 2 * high["spacing_m"]
    centred, _ = layers(ground_grid_origin="centred")
    assert centred["grid_origin"] == "centred" and 0.0 not in list(centred["x_m"])
    with pytest.raises(ValueError, match="node_on_axis"):
        layers(ground_grid_origin="shifted")
    # The scenario file writes the key only where it is not the default, and reads it back.
    text = hosts.scenario(8.0, 0.1, sensors, mirrors, [0.0, 8000.0], [0.7, 0.3], 0.16).to_toml()
    assert text.count('grid_origin = "node_on_axis"') == 1 and "centred" not in text
    assert fewha.Scenario.from_toml(text).layers[0]["grid_origin"] == "node_on_axis"


def test_sensor_nodes_refine_every_sensor_alike():
    """``sensor_nodes`` multiplies every sensor's nodes per subaperture side (the coarse
    sensor keeps its ratio to the finest); outside 1..8 it is a ValueError."""
    active = np.ones((8, 8), bool)
    sensors = [
        hosts.Sensor((10.0, 0.0), 8, active, height_m=90e3, noise_nm=20.0),
        hosts.Sensor((0.0, 10.0), 2, np.ones((2, 2), bool), noise_nm=10.0),
    ]
    mirrors = [hosts.Mirror(0.0, 9, 1.0), hosts.Mirror(8000.0, 10, 1.0139)]

    def nodes(**kw):
        s = hosts.scenario(8.0, 0.1, sensors, mirrors, [0.0, 8000.0], [0.7, 0.3], 0.16, **kw)
        return [w["nodes_per_subaperture"] for w in s.to_dict()["wfs"]]

    assert nodes() == [1, 4]
    assert nodes(sensor_nodes=2) == [2, 8]
    for bad in (0, 9, 1.5, "2"):
        with pytest.raises(ValueError, match="sensor_nodes"):
            nodes(sensor_nodes=bad)
