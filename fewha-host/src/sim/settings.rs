//! What the simulation needs beyond the reconstructor's configuration: the true atmosphere,
//! the loop rate and length, the evaluation (probe directions, wavelength, pupil sampling),
//! the sensor model's fidelity and noise sources, and the random seed.
//!
//! Units here are SI (metres, seconds, radians) except where a field says otherwise; phase
//! and slopes are nanometres of optical path difference, as in the core.

/// One layer of the simulated (true) atmosphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurbulentLayer {
    /// Height above the telescope, metres.
    pub height: f64,
    /// Fraction of the total C_n^2 (the fractions of a profile sum to 1).
    pub fraction: f64,
    /// Wind speed, m/s.
    pub wind_speed: f64,
    /// Wind direction, radians from +x towards +y.
    pub wind_direction: f64,
}

/// The simulated atmosphere.
#[derive(Clone, Debug, PartialEq)]
pub struct Atmosphere {
    /// A name for the profile (the provenance of every output names it; may be empty).
    pub name: String,
    /// Fried parameter at 500 nm, metres (the whole profile).
    pub r0: f64,
    /// Von Karman outer scale, metres.
    pub outer_scale: f64,
    /// The layers.
    pub layers: Vec<TurbulentLayer>,
}

/// Settings of one simulation run.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// The true atmosphere.
    pub atmosphere: Atmosphere,
    /// Loop rate, Hz (frozen flow moves each layer by `wind / rate` per step).
    pub loop_rate: f64,
    /// Time steps to run.
    pub steps: usize,
    /// Steps discarded before the long-exposure averages start.
    pub settle: usize,
    /// Evaluate the residual every this many steps.
    pub evaluate_every: usize,
    /// Evaluation wavelengths, metres (K band: 2.2e-6), at least one: Strehl ratios and PSFs
    /// are given at each; the first is the headline one (the single-valued Strehl figures,
    /// the Strehl map).
    pub wavelengths: Vec<f64>,
    /// Probe directions `[theta_x, theta_y]`, radians.
    pub probes: Vec<[f64; 2]>,
    /// Samples across the diameter of the evaluation pupil grid.
    pub pupil_samples: usize,
    /// Samples per subaperture side of the geometric sensors (at least 4).
    pub wfs_oversampling: usize,
    /// RMS tip and tilt jitter of each laser guide star per axis, radians (up-link jitter:
    /// the laser sensor sees it, cannot tell it from turbulence, and is tip-tilt blind).
    pub lgs_jitter: f64,
    /// Add Gaussian measurement noise of each sensor's `noise_sigma`.
    pub noise: bool,
    /// Random seed of the atmosphere, jitter and noise.
    pub seed: u64,
    /// Also compute long-exposure point-spread functions by FFT (slower).
    pub psf: bool,
    /// Elongated laser spots in the simulated sensors (the truth; the reconstructor models
    /// them only if its sensors' `elongation` is set), or `None` for round spots.
    pub elongated_spots: Option<SpotElongation>,
}

/// Elongated laser spots with side launch: each laser is launched from the pupil edge
/// region at `launch_radius` from the axis, in the azimuth of its guide star.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotElongation {
    /// Distance of the launch positions from the axis, metres.
    pub launch_radius: f64,
    /// Sodium layer thickness, metres.
    pub sodium_thickness: f64,
    /// Round spot size, radians.
    pub spot_size: f64,
}

impl SpotElongation {
    /// The elongation that `wfs` sees (None for a natural guide star).
    pub fn for_sensor(&self, wfs: &fewha_core::Wfs) -> Option<fewha_core::Elongation> {
        if !matches!(wfs.guide_star, fewha_core::GuideStar::Laser { .. }) {
            return None;
        }
        let [x, y] = [wfs.direction[0] as f64, wfs.direction[1] as f64];
        let norm = (x * x + y * y).sqrt();
        let (ux, uy) = if norm > 0.0 { (x / norm, y / norm) } else { (1.0, 0.0) };
        Some(fewha_core::Elongation {
            launch: [(self.launch_radius * ux) as f32, (self.launch_radius * uy) as f32],
            sodium_thickness: self.sodium_thickness as f32,
            spot_size: self.spot_size as f32,
            weight: fewha_core::config::ElongatedWeight::Map,
        })
    }
}

/// The MAORY presets' evaluation bands: K first (the headline), then H and J, metres (as
/// the scenario file's micrometres convert, so that they are written back as 2.2, 1.65, 1.25).
pub const K_H_J: [f64; 3] = [2.2 / 1e6, 1.65 / 1e6, 1.25 / 1e6];

/// Most evaluation wavelengths of a run.
pub const MAX_WAVELENGTHS: usize = 16;

impl Simulation {
    /// The headline evaluation wavelength (the first), metres.
    pub fn wavelength(&self) -> f64 {
        self.wavelengths.first().copied().unwrap_or(f64::NAN)
    }

    /// Probe directions on an `n x n` grid spanning `field` radians (edge to edge).
    pub fn probe_grid(n: usize, field: f64) -> Vec<[f64; 2]> {
        let mut probes = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let at = |k: usize| if n > 1 { (k as f64 / (n - 1) as f64 - 0.5) * field } else { 0.0 };
                probes.push([at(j), at(i)]);
            }
        }
        probes
    }
}
