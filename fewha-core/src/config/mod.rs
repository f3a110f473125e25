//! The reconstructor's configuration: telescope, wavefront sensors, layers, deformable
//! mirrors, mode, solver and control.
//!
//! Every type here is plain data, `Copy`, and constructible in `const` context, so a firmware
//! can hold its whole configuration in a `const` or `static` and size its buffers from it
//! (see [`crate::layout`]). Lists (WFS, layers, DMs, science directions) are borrowed slices,
//! which a `const` item can point at `&[...]` literals and a host can point at a `Vec`.
//!
//! Units: lengths and heights in metres, angles in radians, phase and slopes in any one unit
//! (the host uses nanometres of optical path difference, which the physical default of the
//! regularisation weight assumes; see [`Config::physical_alpha`]).
//!
//! Nothing here is validated on construction; [`Config::validate`] and the plan constructor
//! report the first problem as an [`crate::Error`] naming the field.

mod phases;
mod validate;

pub use crate::wavelet::{Wavelet, WaveletTable};

/// Most wavefront sensors a configuration may have (sizes fixed-capacity tables in the plan).
pub const MAX_WFS: usize = 16;
/// Most reconstructed layers.
pub const MAX_LAYERS: usize = 16;
/// Most deformable mirrors (also the most MOAO science directions).
pub const MAX_DMS: usize = 16;
/// Most PCG iterations per step (`solver.iterations`, and the run-time override).
pub const MAX_ITERATIONS: u32 = 10_000;
/// Most optimisation directions of [`Mode::McaoFit`] (MORFEO's TIPTOP file fits over 17).
pub const MAX_FIT_DIRECTIONS: usize = 32;

/// The telescope aperture: an annulus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Telescope {
    /// Outer diameter D in metres (ELT: 39).
    pub diameter: f32,
    /// Central obstruction as a fraction of the diameter, in [0, 1) (ELT: 0.28).
    pub obstruction: f32,
}

impl Telescope {
    /// A telescope of the given diameter and obstruction ratio.
    pub const fn new(diameter: f32, obstruction: f32) -> Self {
        Self { diameter, obstruction }
    }
}

/// The guide star a wavefront sensor looks at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GuideStar {
    /// A natural guide star at infinity: no cone effect.
    Natural,
    /// A laser guide star at `height` metres (sodium layer: about 90 km): the sensor sees a
    /// cone, and layer h is compressed by `1 - h / height`.
    Laser {
        /// Height of the laser spot above the telescope, in metres.
        height: f32,
    },
}

impl GuideStar {
    /// The cone compression factor `c = 1 - h / H` at layer height `h` (1 for an NGS).
    pub fn cone_factor(&self, h: f64) -> f64 {
        match *self {
            GuideStar::Natural => 1.0,
            GuideStar::Laser { height } => 1.0 - h / height as f64,
        }
    }
}

/// One Shack-Hartmann wavefront sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wfs {
    /// Subapertures across the full diameter, n_s (subaperture size d = D / n_s).
    pub subapertures: u32,
    /// Finite-element nodes per subaperture side, k >= 1 (docs/design.md §3.2; 1 is the paper's
    /// model). See [`default_nodes_per_subaperture`].
    pub nodes_per_subaperture: u32,
    /// Direction of the guide star, `[theta_x, theta_y]` in radians from the axis.
    pub direction: [f32; 2],
    /// The guide star (natural or laser, with its height).
    pub guide_star: GuideStar,
    /// Standard deviation of the slope noise, in the slope unit (OPD difference across one
    /// subaperture).
    pub noise_sigma: f32,
    /// The sensor cannot measure tip and tilt (a laser guide star's up-link jitter): its mean
    /// x- and y-slopes are projected out of the noise weighting.
    pub tip_tilt_blind: bool,
    /// A (fine) cell is illuminated, and a subaperture active, when at least this fraction of
    /// its area is inside the pupil; in (0, 1], default 0.5.
    pub illumination_threshold: f32,
    /// Laser spot elongation (docs/design.md §3.3): `None` models a round spot (the noise is
    /// `noise_sigma` on both axes of every subaperture).
    pub elongation: Option<Elongation>,
}

/// The elongated spot of a laser guide star seen from an extremely large aperture: the sodium
/// layer (thickness `sodium_thickness` at the guide star's height H) is seen from a
/// subaperture at distance r from the laser launch position as a streak of angle
/// `r sodium_thickness / H^2` along the direction from the launch position. The spot's
/// radial size is `sqrt(spot_size^2 + (r sodium_thickness / H^2)^2)`, its tangential size
/// `spot_size`, and the slope noise scales with the size: the subaperture's 2 x 2 covariance
/// is `noise_sigma^2 R diag(1 + e^2, 1) R^T` with `e = r sodium_thickness / (H^2 spot_size)` and
/// R the rotation to the radial direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Elongation {
    /// Launch position in the pupil, `[x, y]` in metres from the axis (side launch: at the
    /// edge).
    pub launch: [f32; 2],
    /// Thickness of the sodium layer, metres (about 10 km).
    pub sodium_thickness: f32,
    /// The round spot's angular size, radians (about 1 arcsec).
    pub spot_size: f32,
    /// How a tip-tilt-blind sensor weights its slopes with these blocks (docs/design.md §3.3).
    pub weight: ElongatedWeight,
}

/// The noise weight of a tip-tilt-blind sensor with an elongated spot, B its blocks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ElongatedWeight {
    /// The exact MAP weight `B - B T (T^T B T)^-1 T^T B` (the default): the inverse of the
    /// noise covariance once tip-tilt is unknown.
    #[default]
    Map,
    /// `Pi B Pi`, Pi the removal of the mean slopes: not the inverse covariance, but measured
    /// slightly better in closed loop at strong elongation with the MAORY presets' tuned alpha
    /// (docs/design.md §3.3), so it stays selectable.
    Projected,
}

impl Wfs {
    /// A laser-guide-star sensor: k = 1, tip-tilt blind, threshold 0.5.
    pub const fn laser(subapertures: u32, direction: [f32; 2], height: f32, noise_sigma: f32) -> Self {
        Self {
            subapertures,
            nodes_per_subaperture: 1,
            direction,
            guide_star: GuideStar::Laser { height },
            noise_sigma,
            tip_tilt_blind: true,
            illumination_threshold: 0.5,
            elongation: None,
        }
    }

    /// A natural-guide-star sensor: k = 1, measures tip-tilt, threshold 0.5.
    pub const fn natural(subapertures: u32, direction: [f32; 2], noise_sigma: f32) -> Self {
        Self {
            subapertures,
            nodes_per_subaperture: 1,
            direction,
            guide_star: GuideStar::Natural,
            noise_sigma,
            tip_tilt_blind: false,
            illumination_threshold: 0.5,
            elongation: None,
        }
    }

    /// The same sensor with k nodes per subaperture side.
    pub const fn with_nodes(mut self, nodes_per_subaperture: u32) -> Self {
        self.nodes_per_subaperture = nodes_per_subaperture;
        self
    }

    /// The same (laser) sensor with an elongated spot.
    pub const fn with_elongation(mut self, elongation: Elongation) -> Self {
        self.elongation = Some(elongation);
        self
    }

    /// The same sensor with another illumination threshold.
    pub const fn with_threshold(mut self, illumination_threshold: f32) -> Self {
        self.illumination_threshold = illumination_threshold;
        self
    }

    /// Fine cells per side of the sensor's grid, k n_s.
    pub const fn fine_cells(&self) -> usize {
        self.subapertures as usize * self.nodes_per_subaperture as usize
    }

    /// Nodes per side of the sensor's finite-element grid, k n_s + 1.
    pub const fn nodes(&self) -> usize {
        self.fine_cells() + 1
    }

    /// Slope values of this sensor (x then y, every subaperture present): 2 n_s^2.
    pub const fn slope_len(&self) -> usize {
        let n = self.subapertures as usize;
        2 * n * n
    }
}

/// The default k of docs/design.md §3.2: the smallest integer with `d / k <=` the finest subaperture
/// size, i.e. `ceil(finest_subapertures / subapertures)` (1 for the finest sensor itself).
pub const fn default_nodes_per_subaperture(subapertures: u32, finest_subapertures: u32) -> u32 {
    if subapertures == 0 {
        return 1;
    }
    let k = finest_subapertures.div_ceil(subapertures);
    if k == 0 {
        1
    } else {
        k
    }
}

/// Where a layer grid's nodes sit relative to the telescope axis (docs/design.md §2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GridOrigin {
    /// Centred like every other grid, `x_j = (j - (n - 1) / 2) delta`: with n even, no node
    /// on the axis, so a ground layer's nodes fall half a spacing off the subaperture corners.
    #[default]
    Centred,
    /// A node on the axis, `x_j = (j - n / 2) delta` (one node more on the negative side):
    /// a ground layer of the subapertures' spacing then has its nodes on their corners.
    NodeOnAxis,
}

/// One reconstructed turbulent layer, discretised on an n x n grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer {
    /// Height above the telescope in metres.
    pub height: f32,
    /// Fraction gamma_l of the total C_n^2 in this layer, in (0, 1].
    pub cn2_fraction: f32,
    /// Grid points per side, n = 2^m.
    pub size: u32,
    /// Grid spacing in metres.
    pub spacing: f32,
    /// Where the grid's nodes sit relative to the axis.
    pub origin: GridOrigin,
}

impl Layer {
    /// A layer at `height` with C_n^2 fraction, n x n centred points of `spacing` metres.
    pub const fn new(height: f32, cn2_fraction: f32, size: u32, spacing: f32) -> Self {
        Self { height, cn2_fraction, size, spacing, origin: GridOrigin::Centred }
    }

    /// The same layer with its nodes placed by `origin`.
    pub const fn with_origin(self, origin: GridOrigin) -> Self {
        Self { origin, ..self }
    }

    /// The (fractional) grid index of the coordinate 0: `(n - 1) / 2` centred, `n / 2` with a
    /// node on the axis.
    pub const fn axis_index(&self) -> f64 {
        match self.origin {
            GridOrigin::Centred => (self.size as f64 - 1.0) / 2.0,
            GridOrigin::NodeOnAxis => (self.size / 2) as f64,
        }
    }

    /// The coordinate of grid index `j` along either axis, metres.
    pub fn coordinate(&self, j: usize) -> f64 {
        (j as f64 - self.axis_index()) * self.spacing as f64
    }

    /// Grid values of the layer, n^2.
    pub const fn len(&self) -> usize {
        let n = self.size as usize;
        n * n
    }

    /// Whether the layer has no grid points (an invalid configuration).
    pub const fn is_empty(&self) -> bool {
        self.size == 0
    }
}

/// One deformable mirror: a centred n_a x n_a actuator grid with bilinear influence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dm {
    /// Conjugation height in metres.
    pub height: f32,
    /// Actuators per side, n_a.
    pub actuators: u32,
    /// Actuator pitch in metres (at the conjugation height).
    pub pitch: f32,
}

impl Dm {
    /// A mirror conjugated at `height` with n_a x n_a actuators of `pitch` metres.
    pub const fn new(height: f32, actuators: u32, pitch: f32) -> Self {
        Self { height, actuators, pitch }
    }

    /// Actuator commands of this mirror, n_a^2.
    pub const fn len(&self) -> usize {
        let n = self.actuators as usize;
        n * n
    }

    /// Whether the mirror has no actuators (an invalid configuration).
    pub const fn is_empty(&self) -> bool {
        self.actuators == 0
    }
}

/// The adaptive-optics mode, which decides how layers are fitted onto mirrors.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Mode<'a> {
    /// Multi-conjugate AO with as many layers as mirrors: DM m takes layer m, interpolated at
    /// its actuators.
    Mcao,
    /// Multi-conjugate AO with any number of layers and mirrors (L > M): the commands minimise
    /// `sum_t w_t || mask (P^DM_t a - P^L_t phi) ||^2` over the optimisation directions t on a
    /// pupil grid (docs/design.md §3.8), by `iterations` CG steps on the normal equations,
    /// warm-started from the previous step's fit.
    McaoFit {
        /// Optimisation directions `[theta_x, theta_y]`, radians.
        directions: &'a [[f32; 2]],
        /// Their weights w_t (non-negative, not all zero).
        weights: &'a [f32],
        /// CG iterations per step.
        iterations: u32,
    },
    /// Laser-tomography AO: one mirror (at the ground) corrects one science direction.
    Ltao {
        /// Science direction `[theta_x, theta_y]` in radians.
        direction: [f32; 2],
    },
    /// Multi-object AO: mirror m corrects science direction m, each looking through all
    /// layers.
    Moao {
        /// One science direction per mirror, in radians.
        directions: &'a [[f32; 2]],
    },
}

impl Mode<'_> {
    /// The mode's name in scenario files and summaries: `mcao`, `mcao-fit`, `ltao`, `moao`.
    pub const fn name(&self) -> &'static str {
        match self {
            Mode::Mcao => "mcao",
            Mode::McaoFit { .. } => "mcao-fit",
            Mode::Ltao { .. } => "ltao",
            Mode::Moao { .. } => "moao",
        }
    }
}

/// Number of decomposition levels of the wavelet transform.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Levels {
    /// The full decomposition, J = log2 n (one approximation coefficient).
    Full,
    /// A fixed J, 1 <= J <= log2 n for every layer.
    Fixed(u32),
}

/// The regularisation weight alpha of the prior term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Regularization {
    /// `scale` times the physical default derived from r0, the layer domain and the noise
    /// unit ([`Config::physical_alpha`]); `scale = 1` is the default.
    Physical {
        /// Multiplier of the physical default (a tuning knob; must be finite and > 0).
        scale: f32,
    },
    /// An explicit alpha (finite, > 0).
    Fixed(f32),
}

/// The iterative solver and its regularisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solver {
    /// PCG iterations per time step (4 "speed" to 8 "quality").
    pub iterations: u32,
    /// The prior weight alpha.
    pub regularization: Regularization,
    /// Fried parameter r0 in metres at 500 nm, used by the physical default of alpha.
    pub r0: f32,
}

impl Solver {
    /// `iterations` PCG steps, the physical alpha, r0 = 0.157 m.
    pub const fn new(iterations: u32) -> Self {
        Self { iterations, regularization: Regularization::Physical { scale: 1.0 }, r0: 0.157 }
    }
}

/// The layers' representation: the wavelet basis of every layer grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Basis {
    /// Wavelet of the layer representation (db3 by default).
    pub wavelet: Wavelet,
    /// Decomposition levels.
    pub levels: Levels,
}

impl Basis {
    /// db3 with the full decomposition.
    pub const DEFAULT: Basis = Basis { wavelet: Wavelet::Db3, levels: Levels::Full };
}

impl Default for Basis {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Open or closed loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoopMode {
    /// The sensors see the atmosphere corrected by the mirrors; pseudo-open-loop slopes.
    Closed,
    /// The sensors see the uncorrected atmosphere.
    Open,
}

/// The control law, with the control of the modes no sensor sees (docs/design.md §3.10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Control {
    /// Open or closed loop.
    pub loop_mode: LoopMode,
    /// Integrator gain in (0, 1].
    pub gain: f32,
    /// Remove the pistons no sensor sees, every step: the PCG's search directions carry no layer
    /// piston (`Pi J^-1 Pi`) and each mirror's mean leaves the new commands. On by default.
    pub remove_piston: bool,
    /// Leak of the integrator in [0, 1): the new commands start from `(1 - leak) a^(0)`, which
    /// bounds every mode the loop does not drive, seen or not. 0 (no leak) by default.
    pub leak: f32,
    /// The loop's delay in frames, 1 to [`Control::MAX_DELAY`]: the slopes given to a step
    /// were measured through the commands that the step `delay` steps before produced (2 by
    /// default, fewha's two-step delay: the slopes of step t see the commands of step t - 2,
    /// a frame of integration and a frame of read-out and computation). The closed loop's
    /// pseudo-open-loop slopes and its integrator use those commands, a^(1 - delay); the
    /// state keeps the `delay - 1` before a^(0) (docs/design.md §3.8).
    pub delay: u32,
}

impl Control {
    /// The longest loop delay, frames.
    pub const MAX_DELAY: u32 = 8;

    /// The default loop delay, frames: the slopes of step t see the commands of step t - 2.
    pub const TWO_STEP_DELAY: u32 = 2;

    /// Closed loop with the given gain, piston removal on, no leak, the two-step delay.
    pub const fn closed(gain: f32) -> Self {
        Self { loop_mode: LoopMode::Closed, gain, remove_piston: true, leak: 0.0, delay: Self::TWO_STEP_DELAY }
    }

    /// Open loop with the given gain, piston removal on, no leak, the two-step delay.
    pub const fn open(gain: f32) -> Self {
        Self { loop_mode: LoopMode::Open, gain, remove_piston: true, leak: 0.0, delay: Self::TWO_STEP_DELAY }
    }

    /// This law with the given loop delay, frames.
    pub const fn with_delay(self, delay: u32) -> Self {
        Self { delay, ..self }
    }

    /// How many earlier command vectors the state keeps: `delay - 1` (0 for an invalid 0).
    pub const fn history_len(&self) -> usize {
        self.delay.saturating_sub(1) as usize
    }

    /// This law with the piston removal on or off.
    pub const fn with_piston_removal(self, remove_piston: bool) -> Self {
        Self { remove_piston, ..self }
    }

    /// This law with the given leak.
    pub const fn with_leak(self, leak: f32) -> Self {
        Self { leak, ..self }
    }

    /// The factor on a^(0) in the control law for `gain`: `1 - leak` in closed loop,
    /// `(1 - gain)(1 - leak)` in open loop (rounded to f32 in that order; exactly `1` and
    /// `1 - gain` without a leak).
    pub fn retain(&self, gain: f32) -> f32 {
        let keep = 1.0 - self.leak;
        match self.loop_mode {
            LoopMode::Closed => keep,
            LoopMode::Open => (1.0 - gain) * keep,
        }
    }
}

/// The whole configuration of a reconstructor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config<'a> {
    /// The telescope.
    pub telescope: Telescope,
    /// The wavefront sensors, in slope-vector order.
    pub wfs: &'a [Wfs],
    /// The reconstructed layers, in coefficient-vector order.
    pub layers: &'a [Layer],
    /// The deformable mirrors, in command-vector order.
    pub dms: &'a [Dm],
    /// MCAO, LTAO or MOAO.
    pub mode: Mode<'a>,
    /// The layers' wavelet basis.
    pub basis: Basis,
    /// The PCG and its regularisation.
    pub solver: Solver,
    /// The control law.
    pub control: Control,
    /// The active-subaperture masks, when the caller gives them (a host simulator's valid
    /// subapertures): every sensor's `n_s^2` values in sensor order, row-major, 1 where the
    /// subaperture's slopes are used and 0 where they are not. `None` (the default) measures
    /// them from the pupil and each sensor's `illumination_threshold`
    /// ([`Wfs::active_subapertures`]). A given active subaperture whose fine cells the pupil
    /// leaves all unlit is modelled as fully lit.
    pub subaperture_masks: Option<&'a [u8]>,
    /// The slope-noise covariance of every subaperture, when the caller gives it (a host's
    /// calibrated noise-equivalent angles, per subaperture): every sensor's `n_s^2` triples
    /// `[c_xx, c_xy, c_yy]` in sensor order, row-major, in slope units squared. The
    /// weighting is then the inverse of each 2 x 2 block (docs/design.md §3.3) instead of
    /// `noise_sigma^-2` (a sensor with one of these must not also model an elongation).
    /// Values of inactive subapertures are not read. `None` (the default) uses
    /// `noise_sigma` and the elongation model.
    pub noise_covariances: Option<&'a [f32]>,
}

impl Config<'_> {
    /// Total active-subaperture mask values, the concatenation over WFS of `n_s^2` (the
    /// length of [`Config::subaperture_masks`]).
    pub const fn subaperture_mask_len(&self) -> usize {
        let mut total = 0;
        let mut g = 0;
        while g < self.wfs.len() {
            let n = self.wfs[g].subapertures as usize;
            total += n * n;
            g += 1;
        }
        total
    }

    /// Sensor g's slice of `masks` (a [`Config::subaperture_masks`] of the right length),
    /// empty when it is too short.
    pub fn subaperture_mask_of<'m>(&self, masks: &'m [u8], g: usize) -> &'m [u8] {
        let offset: usize = self.wfs.iter().take(g).map(|w| w.subapertures as usize * w.subapertures as usize).sum();
        let n = self.wfs.get(g).map_or(0, |w| w.subapertures as usize * w.subapertures as usize);
        masks.get(offset..offset + n).unwrap_or(&[])
    }

    /// Total noise-covariance values, `3 n_s^2` per WFS (the length of
    /// [`Config::noise_covariances`]).
    pub const fn noise_covariance_len(&self) -> usize {
        3 * self.subaperture_mask_len()
    }

    /// Sensor g's `3 n_s^2` triples of `covariances` (a [`Config::noise_covariances`] of the
    /// right length), empty when it is too short.
    pub fn noise_covariance_of<'m>(&self, covariances: &'m [f32], g: usize) -> &'m [f32] {
        let offset: usize =
            self.wfs.iter().take(g).map(|w| 3 * w.subapertures as usize * w.subapertures as usize).sum();
        let n = self.wfs.get(g).map_or(0, |w| 3 * w.subapertures as usize * w.subapertures as usize);
        covariances.get(offset..offset + n).unwrap_or(&[])
    }

    /// Whether sensor g's noise weight has per-subaperture 2 x 2 blocks (an elongation model
    /// or given covariances).
    pub const fn noise_blocks_of(&self, g: usize) -> bool {
        self.wfs[g].elongation.is_some() || self.noise_covariances.is_some()
    }

    /// Total slope values, the concatenation over WFS of `2 n_s^2`.
    pub const fn slope_len(&self) -> usize {
        let mut total = 0;
        let mut g = 0;
        while g < self.wfs.len() {
            total += self.wfs[g].slope_len();
            g += 1;
        }
        total
    }

    /// Offset of WFS g's slopes in the slope vector.
    pub const fn slope_offset(&self, g: usize) -> usize {
        let mut total = 0;
        let mut i = 0;
        while i < g && i < self.wfs.len() {
            total += self.wfs[i].slope_len();
            i += 1;
        }
        total
    }

    /// Total wavelet coefficients (= layer grid values), the sum of n_l^2.
    pub const fn coefficient_len(&self) -> usize {
        let mut total = 0;
        let mut l = 0;
        while l < self.layers.len() {
            total += self.layers[l].len();
            l += 1;
        }
        total
    }

    /// Offset of layer l in the coefficient vector.
    pub const fn coefficient_offset(&self, l: usize) -> usize {
        let mut total = 0;
        let mut i = 0;
        while i < l && i < self.layers.len() {
            total += self.layers[i].len();
            i += 1;
        }
        total
    }

    /// Length of the plan's per-block tables (alpha D and J^-1): per layer one row of `n`
    /// values per row band ([`crate::wavelet::band_count`]), `sum (J_l + 1) n_l`.
    pub const fn coefficient_band_len(&self) -> usize {
        self.coefficient_band_offset(self.layers.len())
    }

    /// Offset of layer l's band rows in the per-block tables.
    pub const fn coefficient_band_offset(&self, l: usize) -> usize {
        let mut total = 0;
        let mut i = 0;
        while i < l && i < self.layers.len() {
            total += crate::wavelet::band_count(self.levels_of(i)) * self.layers[i].size as usize;
            i += 1;
        }
        total
    }

    /// Total actuator commands, the sum of n_a^2.
    pub const fn command_len(&self) -> usize {
        let mut total = 0;
        let mut m = 0;
        while m < self.dms.len() {
            total += self.dms[m].len();
            m += 1;
        }
        total
    }

    /// Offset of DM m in the command vector.
    pub const fn command_offset(&self, m: usize) -> usize {
        let mut total = 0;
        let mut i = 0;
        while i < m && i < self.dms.len() {
            total += self.dms[i].len();
            i += 1;
        }
        total
    }

    /// Decomposition levels J of layer l (0 for an invalid size).
    pub const fn levels_of(&self, l: usize) -> u32 {
        let n = self.layers[l].size;
        let full = if n == 0 { 0 } else { n.trailing_zeros() };
        match self.basis.levels {
            Levels::Full => full,
            Levels::Fixed(j) => j,
        }
    }

    /// The layers fitted onto DM m, as a range of layer indices.
    pub const fn fit_layers(&self, m: usize) -> core::ops::Range<usize> {
        match self.mode {
            Mode::Mcao => m..m + 1,
            Mode::Ltao { .. } | Mode::Moao { .. } => 0..self.layers.len(),
            // Fitted through the optimisation directions instead.
            Mode::McaoFit { .. } => 0..0,
        }
    }

    /// The optimisation directions of the least-squares fit (empty unless [`Mode::McaoFit`]).
    pub const fn fit_directions(&self) -> &[[f32; 2]] {
        match self.mode {
            Mode::McaoFit { directions, .. } => directions,
            _ => &[],
        }
    }

    /// Points per side of the fit's pupil grid: the finest sensor's subapertures + 1, spacing
    /// `D / (points - 1)` (0 unless [`Mode::McaoFit`]).
    pub const fn fit_grid_side(&self) -> usize {
        if self.fit_directions().is_empty() {
            return 0;
        }
        let mut n = 0;
        let mut g = 0;
        while g < self.wfs.len() {
            if self.wfs[g].subapertures as usize > n {
                n = self.wfs[g].subapertures as usize;
            }
            g += 1;
        }
        n + 1
    }

    /// The science direction DM m corrects (the axis for MCAO).
    pub const fn fit_direction(&self, m: usize) -> [f32; 2] {
        match self.mode {
            Mode::Mcao | Mode::McaoFit { .. } => [0.0, 0.0],
            Mode::Ltao { direction } => direction,
            Mode::Moao { directions } => {
                if m < directions.len() {
                    directions[m]
                } else {
                    [0.0, 0.0]
                }
            }
        }
    }
}
