//! # fewha-core
//!
//! The Finite Element Wavelet Hybrid Algorithm (FEWHA) for atmospheric tomography, as a
//! `#![no_std]` library that never allocates: every buffer is supplied by the caller and its
//! length is a `const fn` of the configuration ([`Layout`]), so the same code runs in
//! bare-metal firmware, on a multicore host and (mirrored in WGSL) on a GPU. The mathematics
//! and the architecture are described in the repository's `docs/design.md`.
//!
//! ## What a caller needs
//!
//! - [`Config`] (plain, `const`-constructible data) and [`Config::validate`];
//! - [`Layout`]: the lengths of the five arenas; [`Footprint`]: every buffer by name;
//! - [`Reconstructor`]: plan, state and scratch bound together, one [`Reconstructor::step`]
//!   per frame, reporting a [`StepStatus`]; [`Arenas`] owns the arenas in static memory;
//! - [`Serial`], the core's [`Executor`] (thread pools and GPUs live in other crates);
//! - [`Error`] with the offending [`Field`] for everything that can be wrong.
//!
//! [`Plan`], [`PlanStorage`] and [`State`] are the pieces a [`Reconstructor`] binds, for
//! callers that share one plan between several states. [`reference`](mod@reference) is the small
//! configuration and slope sequence that the equivalence checks run everywhere.
//!
//! ## Use
//!
//! The reference configuration on a host, with heap buffers:
//!
//! ```
//! use fewha_core::reference::{SlopeSequence, CONFIG, SEED};
//! use fewha_core::{Buffers, Layout, Reconstructor, Serial};
//!
//! let layout = Layout::new(&CONFIG)?;
//! let mut plan_f32 = vec![0.0; layout.plan_f32_len()];
//! let mut plan_u32 = vec![0; layout.plan_u32_len()];
//! let mut plan_u8 = vec![0; layout.plan_u8_len()];
//! let mut state = vec![0.0; layout.state_len()];
//! let mut scratch = vec![0.0; layout.scratch_len()];
//! let buffers = Buffers {
//!     plan_f32: &mut plan_f32,
//!     plan_u32: &mut plan_u32,
//!     plan_u8: &mut plan_u8,
//!     state: &mut state,
//!     scratch: &mut scratch,
//! };
//! let mut reconstructor = Reconstructor::new(CONFIG, buffers)?;
//!
//! let mut slopes = vec![0.0; CONFIG.slope_len()];
//! let mut sequence = SlopeSequence::new(SEED);
//! for _ in 0..3 {
//!     sequence.fill(&mut slopes);
//!     let status = reconstructor.step(&Serial, &slopes)?;
//!     assert!(!status.is_bad());
//! }
//! assert!(reconstructor.commands().iter().any(|&a| a != 0.0));
//! # Ok::<(), fewha_core::Error>(())
//! ```
//!
//! Firmware style: the arenas sized at compile time. On a microcontroller they are a
//! `static` (for example `cortex_m::singleton!(: ReferenceArenas = ReferenceArenas::new())`);
//! a configuration beyond the core's capacities does not compile.
//!
//! ```
//! use fewha_core::reference::CONFIG;
//! use fewha_core::{arenas, Layout, Serial};
//!
//! const LAYOUT: Layout = match Layout::new(&CONFIG) {
//!     Ok(layout) => layout,
//!     Err(_) => panic!("CONFIG exceeds the core's capacities"),
//! };
//! type ReferenceArenas = arenas!(LAYOUT);
//!
//! let arenas: &'static mut ReferenceArenas = Box::leak(Box::new(ReferenceArenas::new()));
//! let mut reconstructor = arenas.reconstructor(CONFIG)?;
//! let slopes = [0.0f32; CONFIG.slope_len()];
//! let status = reconstructor.step(&Serial, &slopes)?;
//! assert!(!status.is_bad());
//! # Ok::<(), fewha_core::Error>(())
//! ```

#![no_std]
// The core's own rules on top of the workspace's lints: no unsafe code, every public item
// documented, no panicking shortcuts (the real-time step never panics), and `core::` paths
// where the item is in core (the tests' `std` included). No fused or reordered arithmetic:
// fewha-core/clippy.toml's `disallowed-methods` (docs/design.md §3.9).
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![deny(clippy::std_instead_of_core, clippy::std_instead_of_alloc, clippy::alloc_instead_of_core)]
#![deny(clippy::disallowed_methods)]

mod arena;
pub mod config;
pub mod error;
mod executor;
pub mod footprint;
pub mod hash;
pub mod layout;
mod operators;
mod plan;
mod reconstructor;
mod reduce;
pub mod reference;
mod simd;
mod solver;
mod wavelet;

pub use config::{
    Basis, Config, Control, Dm, ElongatedWeight, Elongation, GuideStar, Layer, Levels, LoopMode, Mode, Regularization,
    Solver, Telescope, Wavelet, Wfs,
};
pub use error::{Error, Field};
pub use executor::{Executor, Job, Serial};
pub use footprint::Footprint;
pub use layout::Layout;
pub use plan::{BlockConstants, Plan, PlanStorage};
pub use reconstructor::{
    Arenas, BadFrame, Buffers, Frame, OnExecutor, Reconstruct, Reconstructor, State, StepOptions, StepStatus,
};
pub use solver::pcg::Breakdown;

/// Not part of the supported API: the kernels, phases and tables that the GPU executor, the
/// host's benchmarks and the test suites reach into (operators, wavelets, the solver's
/// phases, the plan's tables, the fixed-order sums). They change without notice.
#[doc(hidden)]
pub mod internals {
    /// The matrix-free kernels.
    pub mod operators {
        pub use crate::operators::*;
    }
    /// The plan's building blocks and its operator tables.
    pub mod plan {
        pub use crate::plan::*;
    }
    /// The removal of the pistons no sensor sees.
    pub mod piston {
        pub use crate::reconstructor::piston::*;
    }
    /// The fixed-order sums.
    pub mod reduce {
        pub use crate::reduce::*;
    }
    /// The lane-wise SIMD helpers.
    pub mod simd {
        pub use crate::simd::*;
    }
    /// The system operator's phases, the PCG, the least-squares fit, the workspace.
    pub mod solver {
        pub use crate::solver::*;
    }
    /// The periodic wavelet transforms.
    pub mod wavelet {
        pub use crate::wavelet::*;
    }
}
