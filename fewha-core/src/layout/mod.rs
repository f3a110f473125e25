//! Where every buffer lives: the arenas a reconstructor works in and the regions inside them,
//! all computed by `const fn`s of the configuration.
//!
//! There are five arenas, each one caller-supplied slice (docs/design.md copies this table:
//! `cargo xtask docs` writes it there, `cargo xtask tidy` checks it):
//!
//! | arena | element | holds | lifetime |
//! |---|---|---|---|
//! | plan f32 | `f32` | interpolation weights, subaperture scales, elongated spots' noise blocks, alpha D and J^-1 by row band | built once |
//! | plan u32 | `u32` | interpolation indices | built once |
//! | plan u8 | `u8` | active-subaperture, illuminated-cell and least-squares pupil masks | built once |
//! | state | `f32` | c, r, b_old, a^(0), a^(-1), the least-squares fit's previous commands | carried between steps |
//! | scratch | `f32` | PCG vectors, layer grids, per-layer, per-WFS, per-DM and per-direction work space | one step |
//!
//! Each unit (the PCG, one layer, one WFS, one DM, one optimisation direction, the state ...)
//! declares its regions once, with [`regions!`](crate::regions) in [`plan`], [`scratch`] and
//! here: that declaration is the layout, the carved work view and the footprint's names.
//! Per-unit regions are disjoint, so executors can run units concurrently.
//! [`crate::footprint::Footprint`] lists every region by name.
//!
//! A firmware sizes its `static` arenas with [`Layout::plan_f32_len`] and the other `*_len`
//! functions of a `const` layout (see [`crate::Arenas`]). Offsets are `u32`: a configuration
//! whose arena would exceed 2^32 elements is rejected with a named error.

// The per-unit region tables: public for the GPU executor and the tests, not part of the
// supported API (a caller needs only the `*_len` functions of `Layout`).
#[doc(hidden)]
pub mod plan;
mod regions;
#[doc(hidden)]
pub mod scratch;

#[doc(hidden)]
pub use plan::{AxisTables, PlanLayout};
#[doc(hidden)]
pub use scratch::ScratchLayout;

pub use crate::arena::Region;
use crate::config::Config;
use crate::error::{Error, Field};

/// Appends regions to one arena; remembers whether an offset left the `u32` range.
#[doc(hidden)]
pub struct Cursor {
    next: usize,
    overflow: bool,
}

impl Cursor {
    /// A cursor at element `next` of its arena.
    pub(crate) const fn at(next: usize) -> Self {
        Self { next, overflow: false }
    }

    /// The next `len` elements.
    pub(crate) const fn take(&mut self, len: usize) -> Region {
        match self.next.checked_add(len) {
            Some(end) if end <= u32::MAX as usize => {
                let region = Region { offset: self.next as u32, len: len as u32 };
                self.next = end;
                region
            }
            _ => {
                self.overflow = true;
                Region::EMPTY
            }
        }
    }

    /// The arena's length so far (`None` once a region left the `u32` range).
    pub(crate) const fn len(&self) -> Option<u32> {
        if self.overflow {
            None
        } else {
            Some(self.next as u32)
        }
    }
}

crate::regions! {
    /// The carried state: what one step leaves for the next (the regions of
    /// [`Layout::state`]).
    pub struct StateRegions => StateWork<f32>, "state", (coefficients: usize, commands: usize, history: usize, least_squares: usize) {
        /// Wavelet coefficients c of the latest solve.
        coefficients = coefficients,
        /// Carried PCG residual r = b - M c.
        residual = coefficients,
        /// Right-hand side b of the latest step.
        rhs = coefficients,
        /// Current DM commands a^(0) (the latest output).
        commands = commands,
        /// The earlier DM commands a^(-1), ..., a^(1 - delay), newest first (`delay - 1`
        /// command vectors: a^(-1) alone with the two-step delay, none with a delay of 1).
        previous_commands = history,
        /// The previous step's least-squares fitted commands, the CG's warm start (empty
        /// unless `Mode::McaoFit`).
        least_squares_commands = least_squares,
    }
}

/// The offsets and lengths of every buffer of a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// The three plan arenas.
    pub plan: PlanLayout,
    /// The state arena.
    pub state: StateRegions,
    /// Length of the state arena.
    pub state_len: u32,
    /// The scratch arena.
    pub scratch: ScratchLayout,
}

/// The error for an arena beyond the `u32` offsets.
const fn too_large(arena: &'static str) -> Error {
    Error::invalid(Field::of("layout", arena), "the arena would exceed 2^32 elements")
}

impl Layout {
    /// The layout of a configuration. Fails with the named field when a list exceeds the
    /// core's capacities or a grid side exceeds the largest
    /// ([`Config::check_capacity`]), or when an arena would exceed 2^32 elements; nothing is
    /// clamped. A `const fn`: for a `const` configuration, a failure is a compile error in
    /// `const LAYOUT: Layout = match Layout::new(&CONFIG) { Ok(l) => l, Err(_) => panic!() };`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] naming the list, the grid side or `layout.<arena>`.
    pub const fn new(cfg: &Config) -> Result<Layout, Error> {
        if let Err(e) = cfg.check_capacity() {
            return Err(e);
        }
        let plan = match PlanLayout::new(cfg) {
            Ok(plan) => plan,
            Err(e) => return Err(e),
        };
        let coefficients = cfg.coefficient_len();
        let commands = cfg.command_len();
        let least_squares = if cfg.fit_directions().is_empty() { 0 } else { commands };
        let mut s = Cursor::at(0);
        let history = cfg.control.history_len().saturating_mul(commands);
        let state = StateRegions::take(&mut s, coefficients, commands, history, least_squares);
        let Some(state_len) = s.len() else {
            return Err(too_large("state"));
        };
        let scratch = match ScratchLayout::new(cfg) {
            Ok(scratch) => scratch,
            Err(e) => return Err(e),
        };
        Ok(Layout { plan, state, state_len, scratch })
    }

    /// Elements of the plan f32 arena.
    pub const fn plan_f32_len(&self) -> usize {
        self.plan.f32_len as usize
    }

    /// Elements of the plan u32 arena.
    pub const fn plan_u32_len(&self) -> usize {
        self.plan.u32_len as usize
    }

    /// Elements of the plan u8 arena.
    pub const fn plan_u8_len(&self) -> usize {
        self.plan.u8_len as usize
    }

    /// Elements of the state arena.
    pub const fn state_len(&self) -> usize {
        self.state_len as usize
    }

    /// Elements of the scratch arena.
    pub const fn scratch_len(&self) -> usize {
        self.scratch.len as usize
    }
}

/// The smaller of two counts.
pub(crate) const fn min(a: usize, b: usize) -> usize {
    if a < b {
        a
    } else {
        b
    }
}

/// The larger of two counts.
pub(crate) const fn max(a: usize, b: usize) -> usize {
    if a > b {
        a
    } else {
        b
    }
}
