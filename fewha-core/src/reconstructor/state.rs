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

    /// The commands before, a^(-1).
    pub fn previous_commands(&self) -> &[f32] {
        region(self.buffer, self.regions.previous_commands)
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
    pub(crate) fn parts(&mut self) -> StateWork<'_> {
        self.regions.carve(&mut Carver::new(&mut *self.buffer))
    }
}
