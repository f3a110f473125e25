//! The carried state of a reconstructor in one caller buffer (its regions are
//! [`crate::layout::StateRegions`]).

use crate::arena::{region, Carver};
use crate::error::Error;
use crate::layout::{StateRegions, StateWork};
use crate::plan::Plan;

/// The carried state of a reconstructor: c, r, b_old, a^(0), a^(-1) (and the least-squares
/// warm start) in one caller buffer of [`crate::Layout::state_len`] elements.
pub struct State<'a> {
    buffer: &'a mut [f32],
    regions: StateRegions,
}

impl<'a> State<'a> {
    /// Takes `buffer` (of `plan.layout().state_len()` elements) as the state of `plan` and
    /// resets it: zero coefficients, residual, right-hand side and commands.
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] when `buffer` does not have the layout's length.
    pub fn new(plan: &Plan, buffer: &'a mut [f32]) -> Result<Self, Error> {
        Error::check_len("state", plan.layout().state_len(), buffer.len())?;
        let mut state = Self { buffer, regions: plan.layout().state };
        state.reset();
        Ok(state)
    }

    /// Zeroes everything: a cold start with flat mirrors.
    pub fn reset(&mut self) {
        self.buffer.fill(0.0);
    }

    /// Zeroes the warm-start part (c, r, b_old and the least-squares fit), keeping the mirror
    /// commands.
    pub fn reset_warm_start(&mut self) {
        let p = self.parts();
        p.coefficients.fill(0.0);
        p.residual.fill(0.0);
        p.rhs.fill(0.0);
        p.least_squares_commands.fill(0.0);
    }

    /// The latest mirror commands a^(0) (DM after DM, row-major).
    pub fn commands(&self) -> &[f32] {
        region(self.buffer, self.regions.commands)
    }

    /// The earlier commands a^(-1), ..., a^(1 - delay), newest first ([`crate::Control::delay`]
    /// `- 1` vectors of [`crate::Config::command_len`]: a^(-1) alone with the default
    /// two-step delay, empty with a delay of 1).
    pub fn previous_commands(&self) -> &[f32] {
        region(self.buffer, self.regions.previous_commands)
    }

    /// The commands the latest slopes were measured through, a^(1 - delay): the oldest of
    /// [`Self::previous_commands`], or a^(0) with a delay of 1. The closed loop's
    /// pseudo-open-loop slopes add the mirrors' slopes of these.
    pub fn measured_commands(&self) -> &[f32] {
        measured(self.commands(), self.previous_commands())
    }

    /// The wavelet coefficients c of the latest solve.
    pub fn coefficients(&self) -> &[f32] {
        region(self.buffer, self.regions.coefficients)
    }

    /// The carried PCG residual r.
    pub fn residual(&self) -> &[f32] {
        region(self.buffer, self.regions.residual)
    }

    /// The right-hand side b of the latest step.
    pub fn rhs(&self) -> &[f32] {
        region(self.buffer, self.regions.rhs)
    }

    /// The whole state buffer (for hashing and checkpoints).
    pub fn as_slice(&self) -> &[f32] {
        self.buffer
    }

    /// Whether this state was made for a plan with these state regions.
    pub(crate) fn matches(&self, regions: &StateRegions, len: usize) -> bool {
        self.regions == *regions && self.buffer.len() == len
    }

    /// The regions, carved.
    ///
    /// [`measured`] and [`commit`] read and advance the command history in it.
    pub(crate) fn parts(&mut self) -> StateWork<'_> {
        self.regions.carve(&mut Carver::new(&mut *self.buffer))
    }
}

/// The commands the slopes were measured through, from a^(0) and the history a^(-1), ...:
/// the history's oldest vector, or a^(0) when there is none (a delay of 1).
pub(crate) fn measured<'b>(commands: &'b [f32], history: &'b [f32]) -> &'b [f32] {
    match history.len().checked_sub(commands.len()) {
        Some(oldest) if !history.is_empty() => &history[oldest..],
        _ => commands,
    }
}

/// Advances the history by one step before a^(0) is overwritten: a^(-k) = a^(-k+1) for the
/// older vectors, then a^(-1) = a^(0) (nothing with a delay of 1).
pub(crate) fn commit(commands: &[f32], history: &mut [f32]) {
    let n = commands.len();
    if n == 0 || history.len() < n {
        return;
    }
    history.copy_within(..history.len() - n, n);
    history[..n].copy_from_slice(commands);
}
