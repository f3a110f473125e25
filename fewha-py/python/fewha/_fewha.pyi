"""Type stubs of the extension module (the classes the ``fewha`` package re-exports)."""

from os import PathLike
from typing import Any, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

EXECUTORS: tuple[str, ...]
"""The executors of this build: ("serial", "threads"), and "gpu" in a build with the ``gpu``
feature (``MATURIN_PEP517_ARGS="--features gpu" pip install ./fewha-py``)."""

class ConfigurationError(ValueError):
    """A configuration or scenario value is out of range; ``field`` names it
    (``control.gain``, ``simulation.atmosphere.r0``), as the Rust error does."""

    field: Optional[str]

class DeviceError(RuntimeError):
    """The GPU could not be opened, or a step on it failed."""

def reference_sequence(n: int, steps: int, seed: Optional[int] = None) -> npt.NDArray[np.float32]:
    """``steps`` frames of ``n`` slopes of the deterministic reference sequence, (steps, n)."""

def fingerprint(values: npt.NDArray[np.float32]) -> int:
    """The FNV-1a hash of the bits of a float32 vector (the reference lines' fingerprints)."""

def presets() -> list[tuple[str, str]]:
    """The built-in scenarios: (name, one line on it)."""

class Scenario:
    """A reconstructor configuration and its simulation settings (the TOML format of
    ``fewha preset NAME``). Every value is checked when it is made."""

    def __init__(self, source: Union[str, PathLike[str]]) -> None:
        """A preset name (``fewha.presets()``) or a TOML file."""
    @staticmethod
    def preset(name: str) -> "Scenario":
        """A built-in scenario by name."""
    @staticmethod
    def from_file(path: Union[str, PathLike[str]]) -> "Scenario":
        """A scenario file (TOML)."""
    @staticmethod
    def from_toml(text: str) -> "Scenario":
        """A scenario from TOML text."""
    @staticmethod
    def from_dict(values: dict[str, Any]) -> "Scenario":
        """A scenario from Python values: the file's tables and keys as a dict (numbers,
        strings, booleans, lists, numpy arrays), read and checked exactly as the file is;
        without "simulation", the reconstructor alone with the default simulation settings."""
    def to_toml(self) -> str:
        """The scenario as TOML."""
    def to_dict(self) -> dict[str, Any]:
        """The scenario as a dict of the file's tables and keys (``from_dict`` reads it back)."""
    @property
    def name(self) -> str:
        """The preset name or the file it came from."""
    @property
    def slope_count(self) -> int:
        """Length of the slope vector (all sensors in order, each x then y slopes)."""
    @property
    def command_count(self) -> int:
        """Length of the command vector (all mirrors in order)."""
    @property
    def diameter(self) -> float:
        """Telescope diameter, m."""
    @property
    def obstruction(self) -> float:
        """Central obstruction, fraction of the diameter."""
    @property
    def sensors(self) -> list[dict[str, Any]]:
        """Per sensor: kind, direction_arcsec, height_m, subapertures, active (n_s x n_s bool
        array), slope_offset, slope_count, noise_sigma_nm, tip_tilt_blind, elongated."""
    @property
    def layers(self) -> list[dict[str, Any]]:
        """Per reconstructed layer: height_m, cn2_fraction, size, spacing_m, x_m."""
    @property
    def mirrors(self) -> list[dict[str, Any]]:
        """Per mirror: height_m, actuators, pitch_m, x_m, command_offset, command_count."""
    @property
    def simulation(self) -> dict[str, Any]:
        """The ``[simulation]`` table: keys, units and values as the scenario file writes them
        (docs/simulation.md's key table)."""
    @property
    def probes_arcsec(self) -> npt.NDArray[np.float64]:
        """The simulation's probe directions, an (n, 2) array in arcsec."""
    @property
    def steps(self) -> int:
        """Time steps the simulation runs."""
    @property
    def loop_rate_hz(self) -> float:
        """Loop rate, Hz."""

class StepResult:
    """What one step did (Rust's ``StepStatus``) and the commands after it."""

    good: bool
    frame: str
    kind: Optional[str]
    reason: Optional[str]
    wfs: Optional[int]
    index: Optional[int]
    iterations: int
    residual_norm: float
    commands: npt.NDArray[np.float32]
    mirrors: list[npt.NDArray[np.float32]]
    borrowed: bool
    slopes_address: int
    compute_ms: float

class Reconstructor:
    """The real-time reconstructor of a scenario's configuration."""

    def __init__(self, scenario: Scenario, executor: str = "serial", threads: Optional[int] = None) -> None:
        """Builds the plan and a zero state; ``executor`` is "serial", "threads" (``threads``
        threads, all cores by default) or "gpu" (a build with the ``gpu`` feature; otherwise
        ``DeviceError``)."""
    def mirror_slopes(self, commands: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """The forward model of the mirrors: the slopes (nm) the commands (nm) give,
        ``Gamma P^DM a`` (the term the closed-loop step adds to the measured slopes)."""
    def interaction_matrix(self, mirror: Optional[int] = None) -> npt.NDArray[np.float32]:
        """fewha's interaction matrix of one mirror (all when None): (slope_count,
        actuators), one column per 1 nm actuator poke."""
    def step(self, slopes: npt.ArrayLike, *, convert: bool = False) -> StepResult:
        """One time step (slopes in nm; float32 is read in place, another dtype converted with
        a warning unless ``convert``). The GIL is released while it computes."""
    def step_host(self, map: HostMap, slopes: npt.ArrayLike) -> tuple[npt.NDArray[np.float64], bool, float]:
        """One step inside a host: the host's slopes through ``map`` into fewha's, the step,
        the commands through the map's fits; ``(host commands, good, compute_ms)``."""
    def reset(self) -> None:
        """A cold start with flat mirrors."""
    def state_vector(self) -> npt.NDArray[np.float32]:
        """The whole state vector, as Rust's ``State::as_slice``."""
    @property
    def commands(self) -> npt.NDArray[np.float32]:
        """The latest commands (nm)."""
    @property
    def state(self) -> dict[str, npt.NDArray[np.float32]]:
        """coefficients, residual, rhs, commands, previous_commands."""
    def layers(self, unit: str = "nm") -> list[dict[str, Any]]:
        """The reconstructed layers: phase (n x n, in ``unit``), x_m, height_m."""
    @property
    def executor(self) -> str: ...
    @property
    def threads(self) -> int: ...
    @property
    def alpha(self) -> float:
        """The prior weight of the plan."""

class HostMap:
    """A host simulator's slopes into fewha's and fewha's commands into the host's, compiled
    once for ``Reconstructor.step_host``."""

    def __init__(
        self,
        destination: npt.ArrayLike,
        scale: npt.ArrayLike,
        slope_count: int,
        blocks: Sequence[tuple[npt.ArrayLike, int, npt.ArrayLike]],
        outputs: int,
        host: str = "the host",
    ) -> None: ...
    @property
    def host_slopes(self) -> int: ...
    @property
    def slope_count(self) -> int: ...
    @property
    def command_count(self) -> int: ...
    @property
    def outputs(self) -> int: ...

class SimulationResult:
    """What a simulation measured (see ``fewha.simulate``)."""

    summary: dict[str, Any]
    strehl: npt.NDArray[np.float64]
    rms_nm: npt.NDArray[np.float64]
    uncorrected_strehl: npt.NDArray[np.float64]
    uncorrected_rms_nm: npt.NDArray[np.float64]
    times_s: npt.NDArray[np.float64]
    rms_series_nm: npt.NDArray[np.float64]
    uncorrected_rms_series_nm: npt.NDArray[np.float64]
    strehl_series: npt.NDArray[np.float32]
    long_exposure_strehl_series: npt.NDArray[np.float32]
    wavelengths_um: npt.NDArray[np.float64]
    telemetry_steps: npt.NDArray[np.uint64]
    slopes: npt.NDArray[np.float32]
    commands: npt.NDArray[np.float32]
    residuals_nm: npt.NDArray[np.float32]
    psfs: list[dict[str, Any]]
    reconstruction_ms: npt.NDArray[np.float64]
    simulation_ms: npt.NDArray[np.float64]
    complete: bool
    steps_done: int
    wavelength_um: float

def simulate(
    scenario: Scenario,
    steps: Optional[int] = None,
    seed: Optional[int] = None,
    progress: bool = True,
    telemetry_mib: int = 64,
    keep_partial: bool = False,
    budget: bool = False,
    seeds: int = 1,
) -> SimulationResult:
    """The closed loop of ``fewha simulate``; the GIL is released while it runs. ``budget``
    adds the error budget (``summary["budget"]``, as ``fewha simulate --budget``); ``seeds``
    (1 to 1000) runs that many atmospheres, the seed and those after it, and adds every
    figure's mean and standard deviation over them (``summary["seeds"]``, as ``--seeds``)."""
