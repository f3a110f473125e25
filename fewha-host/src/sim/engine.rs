//! The reconstructor a simulation run owns: its configuration, the arenas and the core
//! reconstructor built in them, which borrows both (a self-referencing struct, by
//! ouroboros, as fewha-py's).

// ouroboros's generated code calls `mem::forget` (which the workspace denies for hand-written
// code) and keeps the fields in its own heads, so that rustc sees the declared ones unread.
#![allow(clippy::mem_forget, dead_code)]

use super::scenario::Preset;
use crate::storage::Storage;
use fewha_core::Reconstructor;
use ouroboros::self_referencing;

/// The reconstructor of a run and what it borrows.
#[self_referencing(pub_extras)]
pub(crate) struct Engine {
    pub(crate) preset: Preset,
    pub(crate) storage: Storage,
    #[borrows(preset, mut storage)]
    #[not_covariant]
    pub(crate) reconstructor: Reconstructor<'this>,
}
