//! # fewha-core
//!
//! The Finite Element Wavelet Hybrid Algorithm (FEWHA) for atmospheric tomography, as a
//! `#![no_std]` library that never allocates: every buffer is supplied by the caller and its
//! length is a `const fn` of the configuration ([`Layout`]), so the same code runs in
//! bare-metal firmware, on a multicore host and (mirrored in WGSL) on a GPU.
//!
//! ## Shape
//!
//! - [`config`]: the configuration, plain `const`-constructible data; [`Config::validate`].
//! - [`layout`] and [`footprint`]: the five arenas (plan f32/u32/u8, state, scratch), their
//!   regions, and a named list of every buffer with its bytes.
//! - [`plan`]: the immutable, validated precomputation (masks, interpolation tables, D, J).
//! - [`operators`] and [`wavelet`]: the matrix-free kernels, each over one unit.
//! - [`solver`]: M and b in three executor phases, the fused PCG of Algorithm 2.
//! - [`reconstructor`]: the time step of Algorithm 1 with its [`State`] and [`StepStatus`].
//! - [`executor`]: where units run ([`Serial`] here; thread pools and GPUs elsewhere).
//! - [`reduce`]: the one definition of every sum, which makes all executors bit-identical.
//!
//! ## Use
//!
//! ```text
//! let layout = Layout::new(&CONFIG);           // const-evaluable
//! let plan = Plan::new(CONFIG, PlanStorage { f32s, u32s, u8s }, scratch)?;
//! let mut state = State::new(&plan, state_buffer)?;
//! let status = plan.step(&Serial, &mut state, scratch, &slopes)?;
//! apply(state.commands());
//! ```

#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod arena;
pub mod config;
pub mod error;
pub mod executor;
pub mod footprint;
pub mod hash;
pub mod layout;
pub mod operators;
pub mod plan;
pub mod reconstructor;
pub mod reduce;
pub mod reference;
pub mod reliability;
pub mod simd;
pub mod solver;
pub mod wavelet;

pub use config::{
    Config, Control, Dm, Elongation, GuideStar, Layer, Levels, LoopMode, Mode, Regularization, Solver, Telescope, Wfs,
};
pub use error::{Error, Field};
pub use executor::{Executor, Job, Serial};
pub use footprint::Footprint;
pub use layout::Layout;
pub use plan::{Plan, PlanStorage};
pub use reconstructor::{BadFrame, Frame, State, StepOptions, StepStatus};
pub use wavelet::Wavelet;
