"""FEWHA atmospheric tomography for adaptive optics, from Python.

The Finite Element Wavelet Hybrid Algorithm turns the slopes of several Shack-Hartmann
wavefront sensors into deformable-mirror commands by a few warm-started PCG iterations on a
wavelet-regularised tomography problem. This package is the Rust implementation (the same
code as the ``fewha`` command line tool) with numpy arrays at its edges:

- :class:`Scenario`: a configuration and its simulation settings (a preset, a TOML file or
  text), with its geometry as Python values;
- :class:`Reconstructor`: the real-time step on the serial executor, a thread team or the
  GPU (a build with the ``gpu`` feature; :data:`EXECUTORS` lists this build's executors);
  ``step(slopes)`` returns a :class:`StepResult`;
- :func:`simulate`: the closed-loop simulation of ``fewha simulate``, returning a
  :class:`SimulationResult`.

Units: slopes, commands and phases in nanometres of optical path difference (a slope is the
OPD across one subaperture), directions in arcseconds, lengths in metres.

Errors: a configuration value out of range raises :class:`ConfigurationError` (a
``ValueError`` whose ``field`` names it, as the Rust error does); a wrong argument raises
``ValueError``; a bad frame is a status in the :class:`StepResult`, never an exception.
"""

from ._fewha import (
    EXECUTORS,
    ConfigurationError,
    DeviceError,
    HostMap,
    Reconstructor,
    Scenario,
    SimulationResult,
    StepResult,
    __version__,
    fingerprint,
    presets,
    reference_sequence,
    simulate,
)

__all__ = [
    "EXECUTORS",
    "ConfigurationError",
    "DeviceError",
    "HostMap",
    "Reconstructor",
    "Scenario",
    "SimulationResult",
    "StepResult",
    "__version__",
    "fingerprint",
    "presets",
    "reference_sequence",
    "simulate",
]
