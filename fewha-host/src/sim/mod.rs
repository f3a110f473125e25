//! The end-to-end adaptive-optics simulation around the core's reconstructor.
//!
//! It models the physics independently of the core (so it can catch the core's modelling
//! errors): von Karman phase screens in frozen flow, geometric Shack-Hartmann sensors that
//! average the true wavefront gradient over supersampled subapertures, deformable mirrors
//! with bilinear influence, the two-step loop delay, and the evaluation of the residual
//! wavefront in probe directions (RMS and Strehl).

pub mod atmosphere;
pub mod budget;
pub mod check;
mod engine;
pub mod evaluation;
pub mod fitting;
pub mod mirrors;
pub mod psf;
pub mod pupil;
pub mod run;
pub mod sensors;
pub mod settings;
