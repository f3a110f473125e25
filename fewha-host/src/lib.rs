//! fewha-host: FEWHA on a std host.
//!
//! Home of the thread-pool executor, the simulation harness (atmosphere, sensors, mirrors,
//! evaluation), configuration files and presets, telemetry, and the `fewha` command line.
//! The core reconstructor lives in `fewha-core`; the presets here describe the MAORY
//! benchmark of docs/design.md §5.

pub mod bench;
pub mod cli;
pub mod executor;
pub mod files;
pub mod layers;
pub mod output;
pub mod presets;
pub mod sim;
pub mod storage;

pub use fewha_core as core;
