"""Shared fixtures: the repository's data files and the `fewha` binary the CLI comparison runs."""

import os
import pathlib
import shutil

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"


@pytest.fixture(scope="session")
def data():
    return DATA


@pytest.fixture(scope="session")
def fewha_cli():
    """The `fewha` binary: $FEWHA_CLI (set by `cargo xtask test`), or one on PATH."""
    path = os.environ.get("FEWHA_CLI") or shutil.which("fewha")
    if not path:
        pytest.skip("no fewha binary: set FEWHA_CLI")
    return path


def golden_lines(path):
    return [line for line in path.read_text().splitlines() if line.strip()]


def run_lines(reconstructor, frames):
    """The reference line format of the Rust executors, step by step."""
    import fewha

    lines = []
    for k, frame in enumerate(frames):
        result = reconstructor.step(frame)
        verdict = "good" if result.good else "bad"
        commands = fewha.fingerprint(result.commands)
        state = fewha.fingerprint(reconstructor.state_vector())
        lines.append(
            f"step {k} {verdict} iterations {result.iterations} commands {commands:016x} state {state:016x}"
        )
    return lines
