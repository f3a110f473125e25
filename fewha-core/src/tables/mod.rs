//! The operator tables: everything the system operator M and the right-hand side b read
//! besides their vectors, precomputed once from a validated configuration. [`Operators`]
//! holds the configuration, its layout, the pupil masks ([`pupil`]), the elongated-spot noise
//! blocks ([`elongation`]), the separable interpolation tables ([`interpolation`]) and the
//! prior alpha D ([`BlockConstants`]).
//!
//! The tables sit below the solver: the solver applies M with them, and the plan
//! ([`crate::plan`], above the solver) measures the preconditioner J on them and keeps both.

pub mod block_constants;
pub mod elongation;
pub mod interpolation;
mod operators;
pub mod pupil;

pub use block_constants::BlockConstants;
pub use operators::Operators;
