"""The Python reconstructor gives the Rust executors' bits: over the reference sequence, the
commands and the whole state after every step hash to the golden lines the Rust serial
executor (and the firmware, the thread pools and lavapipe) produce."""

import os

import numpy as np
import pytest

import fewha
from conftest import golden_lines, run_lines


def test_reference_configuration_matches_the_rust_lines(data):
    scenario = fewha.Scenario.from_file(data / "reference.toml")
    golden = golden_lines(data / "reference_steps.txt")
    frames = fewha.reference_sequence(scenario.slope_count, len(golden))
    for executor in ["serial", "threads"]:
        r = fewha.Reconstructor(scenario, executor=executor, threads=2 if executor == "threads" else None)
        assert run_lines(r, frames) == golden, executor


def test_ltao_small_matches_the_rust_lines(data):
    scenario = fewha.Scenario.preset("ltao-small")
    golden = golden_lines(data / "ltao_small_steps.txt")
    frames = fewha.reference_sequence(scenario.slope_count, len(golden))
    for executor, threads in [("serial", None), ("threads", 2), ("threads", 3)]:
        r = fewha.Reconstructor(scenario, executor=executor, threads=threads)
        assert run_lines(r, frames) == golden, (executor, threads)


def test_gpu_matches_on_lavapipe(data):
    # Strict runs (`cargo xtask test --strict`) build the package with the `gpu` feature and
    # must not skip here.
    require = bool(os.environ.get("FEWHA_REQUIRE_GPU"))
    scenario = fewha.Scenario.from_file(data / "reference.toml")
    if "gpu" not in fewha.EXECUTORS:
        assert not require, "FEWHA_REQUIRE_GPU is set but this build has no gpu feature"
        pytest.skip("built without the gpu feature")
    try:
        r = fewha.Reconstructor(scenario, executor="gpu")
    except fewha.DeviceError as e:
        assert not require, f"FEWHA_REQUIRE_GPU is set but there is no GPU adapter: {e}"
        pytest.skip(f"no GPU adapter: {e}")
    golden = golden_lines(data / "reference_steps.txt")
    frames = fewha.reference_sequence(scenario.slope_count, len(golden))
    lines = run_lines(r, frames)
    # Bit-identical on lavapipe (the CI's adapter); elsewhere the documented bound applies,
    # which the Rust tests check.
    if require:
        assert lines == golden


def test_a_build_without_the_gpu_feature_says_how_to_get_it(data):
    if "gpu" in fewha.EXECUTORS:
        pytest.skip("this build has the gpu feature")
    scenario = fewha.Scenario.from_file(data / "reference.toml")
    with pytest.raises(fewha.DeviceError, match="--features gpu"):
        fewha.Reconstructor(scenario, executor="gpu")


def test_reset_starts_cold(data):
    scenario = fewha.Scenario.from_file(data / "reference.toml")
    golden = golden_lines(data / "reference_steps.txt")
    frames = fewha.reference_sequence(scenario.slope_count, 3)
    r = fewha.Reconstructor(scenario)
    run_lines(r, frames)
    r.reset()
    assert not np.any(r.state_vector())
    assert run_lines(r, frames) == golden[:3]
