//! fewha-tests: cross-crate tests (oracles, equivalence, quality) live in `tests/tests/`;
//! this library holds the configurations and helpers they share.

pub mod configs;
pub mod dense;
pub mod gpu;
pub mod reference;
