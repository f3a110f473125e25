//! The end-to-end adaptive-optics simulation around the core's reconstructor.
//!
//! It models the physics independently of the core (so it can catch the core's modelling
//! errors): von Karman phase screens in frozen flow, geometric Shack-Hartmann sensors that
//! average the true wavefront gradient over supersampled subapertures, deformable mirrors
//! with bilinear or Gaussian influence, the two-step loop delay, and the evaluation of the residual
//! wavefront in probe directions (RMS and Strehl). What a run is given is a
//! [`scenario::Scenario`]: the reconstructor's configuration and the [`settings`], whose
//! declaration is also the scenario file's `[simulation]` table ([`units`], [`keys`]).

pub mod atmosphere;
pub mod budget;
pub mod centroid_noise;
pub mod check;
mod engine;
pub mod evaluation;
pub mod fitting;
pub mod keys;
pub mod low_order;
pub mod mirrors;
pub mod modes;
pub mod psf;
pub mod pupil;
pub mod run;
pub mod scenario;
pub mod seeing_psf;
pub mod sensors;
pub mod settings;
pub mod stroke;
pub mod units;
pub mod von_karman;
pub mod zenith;
