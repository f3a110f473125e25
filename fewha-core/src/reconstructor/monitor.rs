//! What a caller measures besides the step, from the same operators: the drift of the
//! carried PCG residual ([`Plan::residual_drift`]) and the right-hand side b that a step
//! forms from a slope vector ([`Plan::right_hand_side`]), whose norm turns the step's
//! [`crate::StepStatus::residual_norm`] into a relative residual. Neither changes the state.

use super::state::State;
use crate::config::LoopMode;
use crate::error::Error;
use crate::executor::Executor;
use crate::plan::Plan;
use crate::reduce::combine;
use crate::solver::system::{apply_system, right_hand_side};
use crate::solver::vector::dot_pair;
use crate::solver::workspace::carve;

impl Plan<'_> {
    /// The drift of the carried PCG residual: `||(b - M c) - r|| / ||b||` for the state's c, r
    /// and b (0 when b = 0), computed with one application of M in `scratch`. The step carries
    /// r recursively and never recomputes it; this periodic check (between steps, at any rate
    /// the loop can afford) shows how far rounding has moved it from the true residual. It
    /// only reads the state, and a step rewrites every scratch element before reading it, so
    /// monitoring never changes the loop's results.
    pub fn residual_drift<E: Executor>(&self, exec: &E, state: &State, scratch: &mut [f32]) -> Result<f32, Error> {
        let cfg = self.config();
        let layout = self.layout();
        Error::check_len("scratch", layout.scratch_len(), scratch.len())?;
        if !state.matches(&layout.state, layout.state_len()) {
            return Err(Error::PlanMismatch { buffer: "state" });
        }
        let (pcg, mut ws) = carve(cfg, layout, scratch);
        let (c, r, b) = (state.coefficients(), state.residual(), state.rhs());
        apply_system(self.operators(), exec, c, pcg.mz, &mut ws);
        // z = (b - M c) - r, then ||z|| / ||b|| with the core's sums.
        for (((z, b), mc), r) in pcg.z.iter_mut().zip(b).zip(pcg.mz.iter()).zip(r) {
            *z = (*b - *mc) - *r;
        }
        let blocks = pcg.dot_partials.len() / 2;
        let (first, second) = pcg.dot_partials.split_at_mut(blocks);
        dot_pair(exec, (&*pcg.z, &*pcg.z), (b, b), first, second);
        let (drift, norm) = (combine(first), combine(second));
        Ok(if norm == 0.0 { 0.0 } else { libm::sqrtf(drift) / libm::sqrtf(norm) })
    }

    /// The right-hand side `b = W A^T C^-1 s~` that the next [`Plan::step`] on `state` forms
    /// from `slopes` (`s~` = the slopes in open loop, the pseudo-open-loop slopes
    /// `s + Gamma P^DM a^(1 - delay)` with [`State::measured_commands`] in closed loop), written
    /// into `b` ([`crate::Config::coefficient_len`] elements) with the step's arithmetic,
    /// using `scratch` (of `layout().scratch_len()` elements; its contents do not matter).
    /// `||b||` scales the step's residual norm into a relative residual. The slopes are not
    /// checked ([`Plan::check_slopes`]): a non-finite slope of an active subaperture gives a
    /// non-finite b. The state is only read.
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] for slopes, `b`, scratch or state of the wrong length, and
    /// [`Error::PlanMismatch`] for a state made for another plan; nothing is written then.
    pub fn right_hand_side<E: Executor>(
        &self,
        exec: &E,
        state: &State,
        slopes: &[f32],
        b: &mut [f32],
        scratch: &mut [f32],
    ) -> Result<(), Error> {
        let cfg = self.config();
        let layout = self.layout();
        Error::check_len("slopes", cfg.slope_len(), slopes.len())?;
        Error::check_len("rhs", cfg.coefficient_len(), b.len())?;
        Error::check_len("scratch", layout.scratch_len(), scratch.len())?;
        if !state.matches(&layout.state, layout.state_len()) {
            return Err(Error::PlanMismatch { buffer: "state" });
        }
        let (_, mut ws) = carve(cfg, layout, scratch);
        let commands = match cfg.control.loop_mode {
            LoopMode::Closed => Some(state.measured_commands()),
            LoopMode::Open => None,
        };
        right_hand_side(self.operators(), exec, slopes, commands, b, &mut ws);
        Ok(())
    }
}
