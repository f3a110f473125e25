//! Dense f64 assembly of the FEWHA system on small configurations: the oracle that the
//! matrix-free operators, the PCG and the warm restart are checked against.
//!
//! `B = A W^T` is assembled column by column by applying the unit kernels (inverse wavelet
//! transform, propagation, Shack-Hartmann) to unit coefficient vectors. The noise weighting
//! `C^-1` and the prior `alpha D` are built independently from their definitions (docs/design.md §3.3
//! and §3.5), not from the core's kernels. Then `M = B^T C^-1 B + alpha D` and
//! `b = B^T C^-1 s`.

use fewha_core::config::{Config, GuideStar, Telescope, Wfs};
use fewha_core::internals::solver::system::{apply_system, right_hand_side};
use fewha_core::internals::solver::workspace::carve;
use fewha_core::internals::wavelet;
use fewha_core::Plan;
use fewha_core::Serial;
use nalgebra::{DMatrix, DVector};

/// The dense system of a plan.
pub struct DenseSystem {
    /// `A W^T`: slopes x coefficients.
    pub forward: DMatrix<f64>,
    /// `C_eta^-1`: slopes x slopes.
    pub noise: DMatrix<f64>,
    /// `alpha D` per coefficient.
    pub prior: DVector<f64>,
    /// `M`.
    pub system: DMatrix<f64>,
}

/// The 2 x 2 slope covariance of subaperture `s` of an elongated laser sensor, from the physics
/// (not from the core's formula): the spot's radial size `sqrt(spot^2 + (r t / H^2)^2)` and
/// tangential size `spot` scale the noise `sigma`, radial meaning along the line from the
/// launch position to the subaperture centre.
pub fn elongated_covariance(telescope: &Telescope, wfs: &Wfs, s: usize) -> nalgebra::Matrix2<f64> {
    let (Some(e), GuideStar::Laser { height }) = (wfs.elongation, wfs.guide_star) else {
        let v = (wfs.noise_sigma as f64).powi(2);
        return nalgebra::Matrix2::new(v, 0.0, 0.0, v);
    };
    let ns = wfs.subapertures as usize;
    let diameter = telescope.diameter as f64;
    let d = diameter / ns as f64;
    let centre = nalgebra::Vector2::new(
        -diameter / 2.0 + ((s % ns) as f64 + 0.5) * d - e.launch[0] as f64,
        -diameter / 2.0 + ((s / ns) as f64 + 0.5) * d - e.launch[1] as f64,
    );
    let streak = centre.norm() * e.sodium_thickness as f64 / (height as f64).powi(2);
    let spot = e.spot_size as f64;
    let radial_size = (spot * spot + streak * streak).sqrt();
    let angle = centre.y.atan2(centre.x);
    let rotation = nalgebra::Rotation2::new(angle).into_inner();
    let sigma = wfs.noise_sigma as f64;
    let diagonal = nalgebra::Matrix2::new((sigma * radial_size / spot).powi(2), 0.0, 0.0, sigma * sigma);
    rotation * diagonal * rotation.transpose()
}

/// `C^-1` of sensor `g` from its definition. B is the inverse of each active subaperture's
/// 2 x 2 covariance ([`elongated_covariance`]; `sigma^-2 I` for a round spot), zero on inactive
/// ones. A sensor that sees tip-tilt is weighted by B; a tip-tilt-blind one by the MAP weight
/// with its tip-tilt of unbounded variance, the limit `B - B T (T^T B T)^-1 T^T B`, T the two
/// tip-tilt columns (ones on the active x slopes, ones on the active y slopes).
pub fn noise_of(telescope: &Telescope, wfs: &Wfs, active: &[u8]) -> DMatrix<f64> {
    noise_from(wfs, active, |s| elongated_covariance(telescope, wfs, s))
}

/// `C^-1` of sensor `g` of `cfg`: [`noise_of`], or with the given covariances
/// (`Config::noise_covariances`, each block `[c_xx, c_xy, c_yy]` widened to f64) in place of
/// the physical ones.
pub fn noise_of_config(cfg: &fewha_core::Config, g: usize, active: &[u8]) -> DMatrix<f64> {
    let wfs = &cfg.wfs[g];
    match cfg.noise_covariances {
        Some(all) => {
            let own = cfg.noise_covariance_of(all, g);
            noise_from(wfs, active, |s| {
                let [xx, xy, yy] = [own[3 * s] as f64, own[3 * s + 1] as f64, own[3 * s + 2] as f64];
                nalgebra::Matrix2::new(xx, xy, xy, yy)
            })
        }
        None => noise_of(&cfg.telescope, wfs, active),
    }
}

/// `C^-1` from each active subaperture's 2 x 2 covariance `covariance(s)`.
fn noise_from(wfs: &Wfs, active: &[u8], covariance: impl Fn(usize) -> nalgebra::Matrix2<f64>) -> DMatrix<f64> {
    let n = active.len();
    let mut b = DMatrix::zeros(2 * n, 2 * n);
    for s in (0..n).filter(|s| active[*s] != 0) {
        let inverse = covariance(s).try_inverse().expect("SPD covariance");
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            b[(i * n + s, j * n + s)] = inverse[(i, j)];
        }
    }
    if !wfs.tip_tilt_blind {
        return b;
    }
    if wfs.elongation.is_some_and(|e| e.weight == fewha_core::ElongatedWeight::Projected) {
        // Pi B Pi, Pi the removal of each axis's mean over the active slopes.
        let projection = noise_block(active, 1.0, true);
        return &projection * b * &projection;
    }
    let mut t = DMatrix::zeros(2 * n, 2);
    for s in (0..n).filter(|s| active[*s] != 0) {
        t[(s, 0)] = 1.0;
        t[(n + s, 1)] = 1.0;
    }
    let bt = &b * &t;
    let g = t.transpose() * &bt;
    match g.try_inverse() {
        Some(g_inverse) => &b - &bt * g_inverse * bt.transpose(),
        None => b,
    }
}

/// The block of `C^-1` for one sensor from its definition: `sigma^-2` on active slopes, with
/// the mean over active slopes of each axis removed for a tip-tilt-blind sensor.
pub fn noise_block(active: &[u8], sigma: f64, tip_tilt_blind: bool) -> DMatrix<f64> {
    let n = active.len();
    let count = active.iter().filter(|a| **a != 0).count() as f64;
    let mut c = DMatrix::zeros(2 * n, 2 * n);
    for half in 0..2 {
        for i in 0..n {
            for j in 0..n {
                if active[i] == 0 || active[j] == 0 {
                    continue;
                }
                let identity = if i == j { 1.0 } else { 0.0 };
                let projection = if tip_tilt_blind { 1.0 / count } else { 0.0 };
                c[(half * n + i, half * n + j)] = (identity - projection) / (sigma * sigma);
            }
        }
    }
    c
}

/// `alpha gamma_l^-1 2^((11/3) j)` per coefficient, from the definition (identical layers).
pub fn prior_from_definition(cfg: &Config, alpha: f64) -> DVector<f64> {
    let mut d = Vec::new();
    for (l, layer) in cfg.layers.iter().enumerate() {
        let n = layer.size as usize;
        for r in 0..n {
            for c in 0..n {
                let (j, _) = wavelet::classify(n, cfg.levels_of(l), r, c);
                d.push(alpha / layer.cn2_fraction as f64 * 2f64.powf(11.0 / 3.0 * j as f64));
            }
        }
    }
    DVector::from_vec(d)
}

impl DenseSystem {
    /// Assembles the dense system of `plan`.
    pub fn assemble(plan: &Plan) -> Self {
        let cfg = plan.config();
        let n_coef = cfg.coefficient_len();
        let n_slopes = cfg.slope_len();
        let mut forward = DMatrix::zeros(n_slopes, n_coef);
        for (l, layer) in cfg.layers.iter().enumerate() {
            let n = layer.size as usize;
            let offset = cfg.coefficient_offset(l);
            let mut scratch = vec![0.0f32; wavelet::scratch_len(n)];
            for k in 0..n * n {
                let mut grid = vec![0.0f32; n * n];
                grid[k] = 1.0;
                wavelet::inverse_2d(cfg.basis.wavelet, cfg.levels_of(l), n, &mut grid, &mut scratch);
                for (g, wfs) in cfg.wfs.iter().enumerate() {
                    let nodes = wfs.nodes();
                    let mut wave = vec![0.0f32; nodes * nodes];
                    let mut slopes = vec![0.0f32; wfs.slope_len()];
                    plan.operators().propagation(g, l).apply(&grid, &mut wave, false);
                    plan.operators().shack_hartmann(g).apply(&wave, &mut slopes);
                    let row0 = cfg.slope_offset(g);
                    for (i, s) in slopes.iter().enumerate() {
                        forward[(row0 + i, offset + k)] = *s as f64;
                    }
                }
            }
        }
        let mut noise = DMatrix::zeros(n_slopes, n_slopes);
        for g in 0..cfg.wfs.len() {
            let block = noise_of_config(cfg, g, plan.operators().active(g));
            let o = cfg.slope_offset(g);
            noise.view_mut((o, o), (block.nrows(), block.ncols())).copy_from(&block);
        }
        let prior = prior_from_definition(cfg, plan.alpha() as f64);
        let system = forward.transpose() * &noise * &forward + DMatrix::from_diagonal(&prior);
        Self { forward, noise, prior, system }
    }

    /// `b = B^T C^-1 s` (non-finite slopes of inactive subapertures are treated as 0, as the
    /// selection does).
    pub fn rhs(&self, slopes: &[f32]) -> DVector<f64> {
        let s =
            DVector::from_iterator(slopes.len(), slopes.iter().map(|v| if v.is_finite() { *v as f64 } else { 0.0 }));
        self.forward.transpose() * (&self.noise * s)
    }

    /// The direct solution of `M c = b` by Cholesky.
    pub fn solve(&self, b: &DVector<f64>) -> Option<DVector<f64>> {
        self.system.clone().cholesky().map(|c| c.solve(b))
    }
}

/// `M x` by the core's matrix-free phases (serial executor), in f32.
pub fn apply_matrix_free(plan: &Plan, x: &[f32]) -> Vec<f32> {
    let cfg = plan.config();
    let mut scratch = vec![0.0f32; plan.layout().scratch_len()];
    let (_, mut ws) = carve(cfg, plan.layout(), &mut scratch);
    let mut out = vec![0.0f32; x.len()];
    apply_system(plan.operators(), &Serial, x, &mut out, &mut ws);
    out
}

/// `b` by the core's matrix-free phases (open loop), in f32.
pub fn rhs_matrix_free(plan: &Plan, slopes: &[f32]) -> Vec<f32> {
    let cfg = plan.config();
    let mut scratch = vec![0.0f32; plan.layout().scratch_len()];
    let (_, mut ws) = carve(cfg, plan.layout(), &mut scratch);
    let mut out = vec![0.0f32; cfg.coefficient_len()];
    right_hand_side(plan.operators(), &Serial, slopes, None, &mut out, &mut ws);
    out
}

impl DenseSystem {
    /// `||a - b||_M / ||b||_M`: the relative error in the energy norm that the PCG minimises.
    ///
    /// The Euclidean norm of a coefficient error is dominated by modes the data cannot see
    /// (each layer's piston above all), whose right-hand side is pure f32 rounding amplified by
    /// `1 / (alpha d)`; they carry no weight in the energy norm, nor in any wavefront a sensor
    /// or a mirror sees.
    pub fn energy_error(&self, a: &[f64], b: &[f64]) -> f64 {
        let d = DVector::from_vec(a.iter().zip(b).map(|(x, y)| x - y).collect());
        let b = DVector::from_vec(b.to_vec());
        ((d.dot(&(&self.system * &d))) / b.dot(&(&self.system * &b))).sqrt()
    }

    /// `||B (a - b)|| / ||B b||`: the relative error of the slopes the coefficients predict.
    pub fn slope_error(&self, a: &[f64], b: &[f64]) -> f64 {
        let pa = &self.forward * DVector::from_vec(a.to_vec());
        let pb = &self.forward * DVector::from_vec(b.to_vec());
        relative_error(pa.as_slice(), pb.as_slice())
    }
}

/// `||a - b|| / ||b||` in f64.
pub fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den).sqrt()
}

/// f32 to f64.
pub fn widen(v: &[f32]) -> Vec<f64> {
    v.iter().map(|x| *x as f64).collect()
}
