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
//! - besides the step: the layer phases `phi = W^T c` of a coefficient vector
//!   ([`Config::layer_phases`]), the right-hand side b a step forms, for a relative residual
//!   ([`Reconstructor::right_hand_side`]), a sensor's active subapertures without a plan
//!   ([`Wfs::active_subapertures`]) and the prior weight alpha ([`Config::alpha`]).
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
mod tables;
mod wavelet;

pub use config::{
    Basis, Config, Control, Dm, ElongatedWeight, Elongation, GridOrigin, GuideStar, Layer, Levels, LoopMode, Mode,
    Regularization, Solver, Telescope, Wavelet, Wfs,
};
pub use error::{Error, Field};
pub use executor::{Executor, Job, Serial};
pub use footprint::Footprint;
pub use layout::Layout;
pub use plan::{Plan, PlanStorage};
pub use reconstructor::{
    Arenas, BadFrame, Buffers, Frame, OnExecutor, Reconstruct, Reconstructor, State, StepOptions, StepStatus,
};
pub use solver::pcg::Breakdown;
pub use tables::BlockConstants;

/// Not part of the supported API: the kernels, phases and tables that the GPU executor, the
/// benchmarks (fewha-cli's `bench/`) and the test suites reach into. They change without
/// notice. Every item is named, with who uses it; what a host's production code needs has a
/// supported form ([`Config::layer_phases`], [`Reconstructor::right_hand_side`],
/// [`Wfs::active_subapertures`], [`Config::alpha`]).
#[doc(hidden)]
pub mod internals {
    /// The matrix-free kernels.
    pub mod operators {
        /// The separable interpolation: fewha-gpu (upload), the benchmarks (flops), the
        /// core's operator and propagation tests.
        pub mod propagation {
            pub use crate::operators::propagation::{Axis, Separable};
        }
        /// The noise weighting: the core's operator tests.
        pub mod noise {
            pub use crate::operators::noise::NoiseWeighting;
        }
        /// Gamma: the core's operator and SIMD tests.
        pub mod shack_hartmann {
            pub use crate::operators::shack_hartmann::ShackHartmann;
        }
    }
    /// The operator tables' construction: the core's operator tests.
    pub mod tables {
        /// The pupil illumination.
        pub mod pupil {
            pub use crate::tables::pupil::illuminate;
        }
        /// The interpolation tables' geometry.
        pub mod interpolation {
            pub use crate::tables::interpolation::{AxisGeometry, Edge};
        }
    }
    /// The removal of the pistons no sensor sees: fewha-gpu (upload, program), the
    /// cross-crate control tests.
    pub mod piston {
        pub use crate::solver::piston::{layer_region, mirror_region, reciprocal};
    }
    /// The fixed-order sums: fewha-gpu (the block size, partial counts and piston regions),
    /// the benchmarks (flops), the core's operator and the cross-crate elongation tests.
    pub mod reduce {
        pub use crate::reduce::{block_count, Region, BLOCK};
    }
    /// The lane-wise SIMD helpers: the benchmarks (the lane type and count: peak, bandwidth),
    /// the core's SIMD tests (the helpers).
    pub mod simd {
        pub use crate::simd::{add_scaled, add_weighted_pair, scaled_from_zero, F32s, LANES};
    }
    /// The solver's phases.
    pub mod solver {
        /// The system operator's phases: the dense oracles (`apply_system`,
        /// `right_hand_side`), the cross-crate control (`fitting`) and fitting
        /// (`inverse_transform`) tests, the core's operator tests (`apply_system`).
        pub mod system {
            pub use crate::solver::system::{apply_system, fitting, inverse_transform, right_hand_side};
        }
        /// The scratch workspace: the users of [`system`]'s phases.
        pub mod workspace {
            pub use crate::solver::workspace::carve;
        }
        /// The least-squares fit: fewha-gpu (its convergence flag), the cross-crate fitting
        /// tests.
        pub mod least_squares {
            pub use crate::solver::least_squares::{fit, CONVERGED};
        }
    }
    /// The periodic wavelet transforms: the benchmarks (`forward_2d`, `inverse_2d`,
    /// `scratch_len`), the dense oracles and the cross-crate control tests, the core's
    /// wavelet and public-API tests (all of them).
    pub mod wavelet {
        pub use crate::wavelet::{
            band_count, band_row, block_count, block_of, classify, forward_2d, forward_levels_split, inverse_2d,
            inverse_2d_into, inverse_2d_into_split, inverse_levels_split, max_levels, row_band, row_scratch_len,
            scratch_len, Orientation, Wavelet,
        };
    }
}
