"""Issue 30 from Python: scenario values name the file's key, the value in its unit and the
range (classes 7, 8, 10, 11); the thread count is bounded before anything starts (class 9)."""

import time

import pytest

import fewha


@pytest.fixture(scope="module")
def maory_text():
    return fewha.Scenario.preset("maory").to_toml()


@pytest.fixture(scope="module")
def ltao():
    return fewha.Scenario.preset("ltao-small")


# (line as printed by `fewha preset maory`, changed line, key, the whole message)
CASES = [
    # class 8: the unit of the file, the key as written, counted from 1
    ("lgs_jitter_arcsec = 0.1", "lgs_jitter_arcsec = -1.0", "simulation.lgs_jitter_arcsec",
     "simulation.lgs_jitter_arcsec: is -1 arcsec; accepted: [0, 10] arcsec"),
    ("height = 12659.282\nactuators = 54", "height = inf\nactuators = 54", "dms[6].height",
     "dms[6].height: is inf m; accepted: [0, 90000] m"),
    ("alpha_scale = 32.0", "alpha_scale = -1.0", "solver.alpha_scale",
     "solver.alpha_scale: is -1; accepted: [0.000000000001, 1000000000000]"),
    ("levels = \"full\"", "levels = 9", "solver.levels",
     "solver.levels: is 9; accepted: \"full\" or [1, 7] (log2 of the smallest layers[].size)"),
    # class 10: negative seeds
    ("seed = 1", "seed = -1", "simulation.seed", "simulation.seed: is -1; accepted: [0, 9223372036854775807]"),
    # class 11: physical ranges
    ("outer_scale = 25.0", "outer_scale = 1e9", "simulation.atmosphere.outer_scale",
     "simulation.atmosphere.outer_scale: is 1000000000 m; accepted: [1, 1000] m"),
    ("wavelengths_um = [2.2,", "wavelengths_um = [22.0,", "simulation.wavelengths_um[1]",
     "simulation.wavelengths_um[1]: is 22 um; accepted: [0.3, 5] um"),
    ("loop_rate = 500.0", "loop_rate = 1e7", "simulation.loop_rate",
     "simulation.loop_rate: is 10000000 Hz; accepted: [1, 100000] Hz"),
    # class 7: nothing would ever be evaluated
    ("evaluate_every = 5", "evaluate_every = 100000", "simulation.evaluate_every",
     "simulation.evaluate_every: is 100000; accepted: [1, 700] (the 700 steps after "
     "simulation.settle = 100 of simulation.steps = 800; more evaluates nothing)"),
]


@pytest.mark.parametrize("line,changed,key,message", CASES)
def test_a_value_out_of_range_names_key_value_and_range(maory_text, line, changed, key, message):
    assert line in maory_text
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.from_toml(maory_text.replace(line, changed, 1))
    assert e.value.field == key
    assert str(e.value) == message


@pytest.mark.parametrize("line,changed,key,message", CASES[:3])
def test_a_file_names_the_key_too(tmp_path, maory_text, line, changed, key, message):
    path = tmp_path / "bad.toml"
    path.write_text(maory_text.replace(line, changed, 1))
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.Scenario.from_file(str(path))
    assert e.value.field == key
    assert str(e.value) == f"{path}: {message}"


def test_a_seed_beyond_the_files_range_is_refused(ltao):
    with pytest.raises(fewha.ConfigurationError) as e:
        fewha.simulate(ltao, steps=3, seed=2**63, progress=False)
    assert e.value.field == "simulation.seed"
    assert str(e.value) == "simulation.seed: is 9223372036854775808; accepted: [0, 9223372036854775807]"
    with pytest.raises(OverflowError):
        fewha.simulate(ltao, steps=3, seed=-1, progress=False)


def test_threads_are_bounded_before_anything_starts(ltao):
    started = time.monotonic()
    for threads in (100000, 1025):
        with pytest.raises(ValueError, match=r"^threads: is %d; accepted: \[1, 1024\]$" % threads):
            fewha.Reconstructor(ltao, executor="threads", threads=threads)
    with pytest.raises(ValueError, match=r"^threads: is 0; accepted: \[1, 1024\]$"):
        fewha.Reconstructor(ltao, executor="threads", threads=0)
    # Refused before the plan is built (which takes a fraction of a second) or any thread starts.
    assert time.monotonic() - started < 5.0
    r = fewha.Reconstructor(ltao, executor="threads", threads=2)
    assert r.threads == 2
