//! fewha-gpu: the whole FEWHA time step on a GPU, through wgpu (Vulkan).
//!
//! A [`GpuReconstructor`] is built from the core's [`fewha_core::Plan`]: it uploads the plan's
//! tables once (interpolation indices and weights, masks, subaperture scales, the prior D, the
//! preconditioner J, the wavelet filters), keeps every vector of the step resident, and per
//! step writes the slopes, records one command buffer with the whole step (pseudo-open-loop
//! slopes, right-hand side, all PCG iterations with their dot products and scalar updates on the
//! device, fitting, control law, commit) and reads back the mirror commands and the status.
//!
//! The WGSL kernels (`kernels.wgsl`) mirror the core's kernels one output element per thread:
//! the same expression, the same terms in the same order, the core's reduction trees
//! (docs/design.md §3.9), gathers where the core scatters (over the same terms in the same order). On lavapipe
//! the commands equal the core's bit for bit; on other adapters, whose compilers may contract
//! a multiply and an add into a fused multiply-add or round divisions differently, `cargo
//! xtask equiv` prints the largest relative difference against a documented bound.
//!
//! - [`abi`]: the shader interface, written once (records, constants, bindings, the kernel
//!   list and their argument structs), rendered as the WGSL header `generated.wgsl`.
//! - [`shader`]: the WGSL module, the generated header followed by `kernels.wgsl`.
//! - [`device`]: finding an adapter (a clear error without one).
//! - [`upload`]: packing the plan's tables and the descriptor records.
//! - [`program`]: the step as a fixed list of dispatches.
//! - [`reconstructor`]: the buffers, the command buffer of a step, the read-back.

pub mod abi;
pub mod device;
pub mod program;
pub mod reconstructor;
pub mod shader;
pub mod upload;

pub use device::Gpu;
pub use fewha_core as core;
pub use reconstructor::{GpuReconstructor, OnPlan};

/// What can go wrong on the GPU side.
#[derive(Debug)]
pub enum GpuError {
    /// No adapter (no driver, no device): the reason from wgpu.
    NoAdapter(String),
    /// The device could not be opened, or it failed during a step.
    Device(String),
    /// A buffer exceeds the adapter's limits.
    TooLarge {
        /// Which buffer.
        buffer: &'static str,
        /// Its size.
        bytes: u64,
    },
    /// An input error reported by the core's checks.
    Core(fewha_core::Error),
}

impl std::fmt::Display for GpuError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GpuError::NoAdapter(reason) => write!(f, "no GPU adapter: {reason}"),
            GpuError::Device(reason) => write!(f, "GPU device: {reason}"),
            GpuError::TooLarge { buffer, bytes } => {
                write!(f, "GPU buffer {buffer} ({bytes} B) exceeds the adapter's limits")
            }
            GpuError::Core(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for GpuError {}
