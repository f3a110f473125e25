//! fewha-host: FEWHA on a std host, as a library.
//!
//! Home of the thread-pool and hot-team executors, the simulation harness (atmosphere,
//! sensors, mirrors, evaluation), scenario files and presets, the data files (FITS, `.npy`)
//! and a run's summary and telemetry. It has no command-line, terminal or plotting
//! dependency: the `fewha` command line, the benchmarks and the pictures are the fewha-cli
//! application built on it; fewha-py and the tests use this library alone. The core
//! reconstructor lives in `fewha-core`; the presets here describe the MAORY benchmark of
//! docs/design.md §5.

pub mod executor;
pub mod files;
pub mod layers;
pub mod output;
pub mod presets;
pub mod sim;
pub mod storage;

pub use fewha_core as core;
