//! The reference problem that every platform runs for the bit-equivalence check
//! (`cargo xtask equiv`): a small `const` configuration that fits a microcontroller, a
//! deterministic slope sequence that any target derives identically, and the per-step
//! fingerprint that is compared.
//!
//! The firmware under QEMU (`tests/firmware`), the host's serial and thread-pool executors and
//! the GPU executor all build [`CONFIG`], feed it [`SlopeSequence::new`]`(`[`SEED`]`)` for
//! [`STEPS`] closed-loop steps and print [`fingerprint`] after each; every line must agree.
//!
//! The sequence uses only integer arithmetic and exact f32 operations (an integer below 2^24
//! converted to f32, a multiplication by a power of two, then lane-wise `+ - *` on finite
//! values), so it is bit-identical on every IEEE-754 target, soft-float ones included.

use crate::config::{Basis, Config, Control, Dm, ElongatedWeight, Elongation, Layer, Mode, Regularization, Solver};
use crate::config::{Telescope, Wfs};
use crate::hash::{fold, hash, FNV_OFFSET};
use crate::reconstructor::{Frame, State, StepStatus};
use core::fmt;

/// Guide-star off-axis angle of the reference system: 20 arcsec, in radians.
const OFF_AXIS: f32 = 9.696_274e-5;

/// The first laser's spot is elongated as at an ELT (launched from 4 m off axis, a 20 km sodium
/// layer, a 0.5 arcsec spot: up to eight spot sizes of streak), so that the reference sequence
/// covers the exact MAP weight of an elongated tip-tilt-blind sensor; the second stays round.
const ELONGATION: Elongation = Elongation {
    launch: [4.0, 0.0],
    sodium_thickness: 20_000.0,
    spot_size: 2.424_068_4e-6,
    weight: ElongatedWeight::Map,
};

const WFS: [Wfs; 3] = [
    Wfs::laser(8, [OFF_AXIS, 0.0], 90_000.0, 1.0).with_elongation(ELONGATION),
    Wfs::laser(8, [-OFF_AXIS, 0.0], 90_000.0, 1.0),
    Wfs::natural(2, [0.0, OFF_AXIS], 0.5).with_nodes(4),
];
const LAYERS: [Layer; 2] = [Layer::new(0.0, 0.6, 16, 1.0), Layer::new(4000.0, 0.4, 16, 1.0)];
const DMS: [Dm; 2] = [Dm::new(0.0, 9, 1.0), Dm::new(4000.0, 9, 1.0)];

/// The reference configuration: an 8 m telescope, two LGS (8 x 8 subapertures, 90 km; the
/// first with an elongated spot) and one NGS (2 x 2, k = 4), two 16 x 16 layers at 0 and 4 km,
/// MCAO with two 9 x 9 mirrors, 4 PCG iterations, closed loop with gain 0.5. Its whole
/// footprint is about 48 kB.
pub const CONFIG: Config<'static> = Config {
    telescope: Telescope::new(8.0, 0.2),
    wfs: &WFS,
    layers: &LAYERS,
    dms: &DMS,
    mode: Mode::Mcao,
    basis: Basis::DEFAULT,
    solver: Solver::new(4),
    control: Control::closed(0.5),
    subaperture_masks: None,
    noise_covariances: None,
};

const MAORY_LGS: f32 = 90_000.0;
const MAORY_WFS: [Wfs; 9] = [
    Wfs::laser(80, [0.000_290_888_22, 0.0], MAORY_LGS, 20.0),
    Wfs::laser(80, [0.000_145_444_11, 0.000_251_916_6], MAORY_LGS, 20.0),
    Wfs::laser(80, [-0.000_145_444_11, 0.000_251_916_6], MAORY_LGS, 20.0),
    Wfs::laser(80, [-0.000_290_888_22, 3.562_353e-20], MAORY_LGS, 20.0),
    Wfs::laser(80, [-0.000_145_444_11, -0.000_251_916_6], MAORY_LGS, 20.0),
    Wfs::laser(80, [0.000_145_444_11, -0.000_251_916_6], MAORY_LGS, 20.0),
    Wfs::natural(2, [-0.000_387_850_95, 4.749_804_2e-20], 10.0).with_nodes(40),
    Wfs::natural(1, [0.000_193_925_47, 0.000_335_888_76], 10.0).with_nodes(80),
    Wfs::natural(1, [0.000_193_925_47, -0.000_335_888_76], 10.0).with_nodes(80),
];
const MAORY_LAYERS: [Layer; 6] = [
    Layer::new(0.0, 0.242, 128, 0.4875),
    Layer::new(90.0, 0.12, 128, 0.4875),
    Layer::new(170.084_34, 0.1558, 128, 0.4875),
    Layer::new(315.456_24, 0.1419, 128, 0.4875),
    Layer::new(2_167.872_6, 0.1774, 128, 0.4875),
    Layer::new(12_659.282, 0.1629, 128, 0.4875),
];
const MAORY_DMS: [Dm; 6] = [
    Dm::new(0.0, 81, 0.4875),
    Dm::new(90.0, 48, 0.830_901_27),
    Dm::new(170.084_34, 48, 0.831_892_55),
    Dm::new(315.456_24, 48, 0.833_692),
    Dm::new(2_167.872_6, 48, 0.856_621_6),
    Dm::new(12_659.282, 54, 0.874_808_9),
];

/// The MAORY benchmark (docs/design.md §5) as a `const`: the ELT, six LGS (80 x 80
/// subapertures) and three NGS, six 128 x 128 layers and six mirrors, 4 PCG iterations, closed
/// loop. Exactly the host's `maory` preset (a host test compares them), so that a bare-metal
/// target can size its static buffers for it and every platform can run [`MAORY_STEPS`] steps
/// of the same sequence.
pub const MAORY: Config<'static> = Config {
    telescope: Telescope::new(39.0, 0.28),
    wfs: &MAORY_WFS,
    layers: &MAORY_LAYERS,
    dms: &MAORY_DMS,
    mode: Mode::Mcao,
    basis: Basis::DEFAULT,
    solver: Solver { iterations: 4, regularization: Regularization::Physical { scale: 32.0 }, r0: 0.157 },
    control: Control::closed(0.4),
    subaperture_masks: None,
    noise_covariances: None,
};

/// Steps of the MAORY sequence (from [`SlopeSequence::new`]`(`[`SEED`]`)`).
pub const MAORY_STEPS: usize = 20;

/// The seed of the reference sequence.
pub const SEED: u64 = 0x5EED_F00D_0000_0001;

/// Steps of the reference sequence.
pub const STEPS: usize = 24;

/// A deterministic stream of slope frames: a fixed pattern whose amplitude drifts from frame to
/// frame, plus uniform noise (SplitMix64), in pixels-equivalent units of order 10.
#[derive(Clone, Debug)]
pub struct SlopeSequence {
    state: u64,
    frame: u32,
}

impl SlopeSequence {
    /// The sequence from `seed`.
    pub const fn new(seed: u64) -> Self {
        SlopeSequence { state: seed, frame: 0 }
    }

    fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform value in [-0.5, 0.5): 24 random bits, exactly representable.
    fn uniform(&mut self) -> f32 {
        ((self.next_u64() >> 40) as u32) as f32 * (1.0 / 16_777_216.0) - 0.5
    }

    /// Writes the next frame into `slopes` (every element).
    pub fn fill(&mut self, slopes: &mut [f32]) {
        // The drift: frame k scales the pattern by 1 + k / 64 (exact for k < 2^18).
        let drift = 1.0 + (self.frame & 0x3_ffff) as f32 * (1.0 / 64.0);
        for (i, s) in slopes.iter_mut().enumerate() {
            // A fixed pattern from the element index: a sawtooth of period 16, values -8..7.
            let pattern = ((i & 15) as f32) - 8.0;
            *s = pattern * drift + 4.0 * self.uniform();
        }
        self.frame = self.frame.wrapping_add(1);
    }
}

/// The fingerprint of a step: the FNV-1a hash of the mirror commands and of the whole state.
pub fn fingerprint(state: &State) -> (u64, u64) {
    (hash(state.commands()), fold(FNV_OFFSET, state.as_slice()))
}

/// One step of the sequence in the line format every platform prints and `cargo xtask equiv`
/// parses: `step <k> <good|bad> iterations <n> commands <hex16> state <hex16>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepLine {
    /// The step, from 0.
    pub step: usize,
    /// Whether the frame was used.
    pub good: bool,
    /// PCG iterations run.
    pub iterations: u32,
    /// [`fingerprint`] after the step: commands, whole state.
    pub fingerprint: (u64, u64),
}

impl StepLine {
    /// The line of step `step` with `status`, fingerprinting `state` after it.
    pub fn new(step: usize, status: &StepStatus, state: &State) -> Self {
        Self::of(step, &status.frame, status.iterations, fingerprint(state))
    }

    /// The line from its parts (a platform that fingerprints its own copy of the state).
    pub fn of(step: usize, frame: &Frame, iterations: u32, fingerprint: (u64, u64)) -> Self {
        Self { step, good: *frame == Frame::Good, iterations, fingerprint }
    }
}

impl fmt::Display for StepLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let verdict = if self.good { "good" } else { "bad" };
        let (commands, state) = self.fingerprint;
        write!(
            f,
            "step {} {verdict} iterations {} commands {commands:016x} state {state:016x}",
            self.step, self.iterations
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_configuration_is_valid() {
        assert_eq!(CONFIG.validate(), Ok(()));
    }

    #[test]
    fn the_sequence_is_deterministic_and_bounded() {
        let (mut a, mut b) = (SlopeSequence::new(SEED), SlopeSequence::new(SEED));
        let (mut x, mut y) = ([0.0f32; 64], [0.0f32; 64]);
        for _ in 0..5 {
            a.fill(&mut x);
            b.fill(&mut y);
            assert_eq!(x.map(f32::to_bits), y.map(f32::to_bits));
            assert!(x.iter().all(|v| v.is_finite() && v.abs() < 20.0));
        }
        // Frame 0, element 0: pattern -8 plus noise in [-2, 2).
        let mut c = SlopeSequence::new(SEED);
        c.fill(&mut x);
        assert!(x[0] >= -10.0 && x[0] < -6.0, "{}", x[0]);
    }
}
