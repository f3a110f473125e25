//! The layout of the one f32 work buffer that holds every vector of a step, in this order:
//!
//! 1. the core's state at the core's offsets ([`core_state`]), so that the state the step
//!    reads and writes in place is read back as the core's `State`;
//! 2. the core's PCG vectors and layer grids, as the core's scratch layout declares them
//!    (`PcgRegions` and `GridRegions` of `fewha_core::layout::scratch`, [`InWork`]): one
//!    declaration for both executors, so a new PCG buffer of the core has its place here
//!    without a line of this crate;
//! 3. the step's own vectors ([`StepVectors`], one list) and, for the least-squares fit, its
//!    CG vectors ([`FitVectors`]);
//! 4. the per-record scratch (pair intermediates, sensor buffers), taken by the packer.
//!
//! [`Work`] hands out the offsets, one region after the other.

use crate::abi::{fit_scalars, pcg_scalars};
use fewha_core::internals::piston;
use fewha_core::internals::reduce::block_count;
use fewha_core::layout::scratch::{GridRegions, PcgRegions};
use fewha_core::layout::Region;
use fewha_core::{Config, Layout};

/// Hands out the work buffer's offsets: each region right after the previous one.
pub(super) struct Work {
    next: usize,
}

impl Work {
    /// The offsets after the core's state.
    pub(super) fn after(state: &CoreState) -> Work {
        Work { next: state.len }
    }

    /// The offset of the next `len` elements.
    pub(super) fn take(&mut self, len: usize) -> usize {
        let at = self.next;
        self.next += len;
        at
    }

    /// Elements of the work buffer (at least one: a zero-sized binding is invalid).
    pub(super) fn len(&self) -> usize {
        self.next.max(1)
    }
}

/// The core's state vectors in the work buffer, at the core's own offsets (so that the state
/// the step reads and writes in place is read back as the core's `State`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CoreState {
    /// Length of the state.
    pub len: usize,
    /// The coefficients c, the residual r, the right-hand side b of the warm start.
    pub c: usize,
    pub r: usize,
    pub b: usize,
    /// The commands a^(0), and those the slopes were measured through, a^(1 - delay) (the
    /// history's oldest; a^(0) itself with a delay of 1).
    pub a0: usize,
    pub a1: usize,
    /// The command history a^(-1), ..., a^(1 - delay), newest first: its start and the
    /// number of command vectors in it.
    pub history: usize,
    pub history_len: usize,
    /// The least-squares fit's commands x (its warm start; `Mode::McaoFit`).
    pub fit_x: usize,
}

/// The core's state offsets: the one place this crate reads the core's state regions.
pub fn core_state(layout: &Layout) -> CoreState {
    let (commands, history) = (layout.state.commands, layout.state.previous_commands);
    let history_len = history.len.checked_div(commands.len).unwrap_or(0) as usize;
    CoreState {
        len: layout.state_len(),
        c: layout.state.coefficients.start(),
        r: layout.state.residual.start(),
        b: layout.state.rhs.start(),
        a0: layout.state.commands.start(),
        a1: match history_len {
            0 => commands.start(),
            n => history.start() + (n - 1) * commands.len as usize,
        },
        history: history.start(),
        history_len,
        fit_x: layout.state.least_squares_commands.start(),
    }
}

/// A unit of the core's scratch arena (the region table of its `regions!` declaration) in the
/// work buffer: every region at `base` plus its offset in the core's scratch arena.
#[derive(Clone, Copy, Debug, Default)]
pub struct InWork<T> {
    /// Where the core's scratch offset 0 lies in the work buffer.
    base: usize,
    /// The core's regions of the unit.
    pub regions: T,
}

impl<T> InWork<T> {
    /// The work offset of the region `pick` selects: `pcg.at(|r| r.z)`.
    pub fn at(&self, pick: impl FnOnce(&T) -> Region) -> usize {
        self.base + pick(&self.regions).start()
    }
}

impl InWork<PcgRegions> {
    /// The two halves of the core's dot partials, as the core's PCG splits them: the block
    /// partials of rho = (r, z), then those of mu = (M z, z).
    pub fn dot_halves(&self) -> (usize, usize) {
        let partials = self.regions.dot_partials;
        (self.base + partials.start(), self.base + partials.start() + partials.count() / 2)
    }
}

/// The core's PCG vectors and layer grids in the work buffer, taken from `work`: the
/// core's scratch arena from offset 0 to the end of those two units is reserved as one block
/// (the units' other regions, if any, unused), so every region keeps its core offset.
pub(super) fn core_scratch(layout: &Layout, work: &mut Work) -> (InWork<PcgRegions>, InWork<GridRegions>) {
    let (pcg, grids) = (layout.scratch.pcg, layout.scratch.grids);
    let end = pcg.regions().iter().chain(&grids.regions()).map(Region::end).max().unwrap_or(0);
    let base = work.take(end);
    (InWork { base, regions: pcg }, InWork { base, regions: grids })
}

/// Declares a struct of work-buffer offsets from one list of vectors: each field is a vector
/// whose length is the named field of the sizes struct, and `assign` takes their offsets one
/// after the other in the order written.
macro_rules! work_vectors {
    (
        $(#[$doc:meta])*
        pub struct $name:ident($sizes:ident) {
            $( $(#[$field_doc:meta])* $field:ident: $len:ident, )*
        }
    ) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default)]
        pub struct $name {
            $( $(#[$field_doc])* pub $field: usize, )*
        }

        impl $name {
            /// Takes every vector's offset, in declaration order.
            pub(super) fn assign(sizes: &$sizes, work: &mut Work) -> Self {
                Self { $( $field: work.take(sizes.$len), )* }
            }
        }
    };
}

/// Blocks of the largest piston region: a layer's approximation block or a mirror's grid.
fn piston_blocks(cfg: &Config) -> usize {
    let layers = (0..cfg.layers.len()).map(|l| piston::layer_region(cfg, l).count());
    let mirrors = (0..cfg.dms.len()).map(|m| piston::mirror_region(cfg, m).count());
    layers.chain(mirrors).map(block_count).max().unwrap_or(0).max(1)
}

/// Lengths of the step's own vectors.
pub(super) struct StepSizes {
    coefficients: usize,
    slopes: usize,
    commands: usize,
    piston_blocks: usize,
    scalars: usize,
}

impl StepSizes {
    /// The lengths for `cfg`.
    pub(super) fn of(cfg: &Config) -> Self {
        StepSizes {
            coefficients: cfg.coefficient_len(),
            slopes: cfg.slope_len(),
            commands: cfg.command_len(),
            piston_blocks: piston_blocks(cfg),
            scalars: pcg_scalars::WORDS,
        }
    }
}

work_vectors! {
    /// Offsets (in f32 elements) of the step's own vectors in the work buffer: those the core
    /// keeps elsewhere (per layer, in registers) or not at all.
    pub struct StepVectors(StepSizes) {
        /// The layers' accumulators (sum_g P^T psi_g) and the wavelet passes' scratch, each
        /// in the coefficient layout.
        acc: coefficients,
        wavelet: coefficients,
        /// The measured slopes of the step (all sensors).
        measured: slopes,
        /// The fitted commands a~ (command layout), then the new commands.
        fit: commands,
        /// Block partials of one piston region (a layer's approximation block, a mirror).
        piston_partials: piston_blocks,
        /// The PCG scalars (`abi::pcg_scalars`).
        scalars: scalars,
    }
}

/// Lengths of the least-squares fit's vectors.
pub(super) struct FitSizes {
    commands: usize,
    dot_blocks: usize,
    scalars: usize,
}

impl FitSizes {
    /// The lengths for `cfg`.
    pub(super) fn of(cfg: &Config) -> Self {
        let commands = cfg.command_len();
        FitSizes { commands, dot_blocks: block_count(commands), scalars: fit_scalars::WORDS }
    }
}

work_vectors! {
    /// Offsets of the least-squares fit's CG vectors in the work buffer.
    pub struct FitVectors(FitSizes) {
        /// The residual r, the direction p, q = A p, the right-hand side y.
        r: commands,
        p: commands,
        q: commands,
        y: commands,
        /// Block partials of the dot pair: the product read, and the pair's second output (the
        /// same product, unread).
        partials: dot_blocks,
        spare_partials: dot_blocks,
        /// The fit's scalars (`abi::fit_scalars`).
        scalars: scalars,
    }
}
