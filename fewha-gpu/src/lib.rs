//! fewha-gpu: the wgpu executor that runs the whole FEWHA time step on a GPU.
//!
//! This crate is the home of the GPU executor (WGSL kernels mirroring the core's kernels
//! and reduction trees, buffers resident on the device, one command buffer per step). It is
//! built in its own issue; until then it only re-exports the core, so that the workspace
//! layout of DESIGN.md section 4 is in place and nothing depends on wgpu yet.

pub use fewha_core as core;
