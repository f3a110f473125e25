//! The reconstruction step of the paper's Algorithm 1 ([`Plan::step`]), over caller-supplied
//! state and scratch.
//!
//! One [`Plan::step`] takes the slope vector measured between the previous two steps and
//! returns the new mirror commands in the [`State`]:
//!
//! 1. reject the frame if a slope of an active subaperture is not finite (inactive ones are
//!    never read, so a NaN there changes nothing);
//! 2. closed loop: pseudo-open-loop slopes `s + Gamma P^DM a^(m)`, a^(m) = a^(1 - delay) the
//!    commands the slopes were measured through ([`crate::Control::delay`]; a^(-1) with the
//!    default two-step delay);
//! 3. `b = W A^T C^-1 s`; warm restart `r = (b - b_old) + r`, `b_old = b`;
//! 4. the PCG from the previous c;
//! 5. fitting `a~ = F W^T c` (for MCAO with L > M, the least-squares fit over the
//!    optimisation directions, warm-started: [`crate::solver::least_squares`]);
//! 6. control: closed loop `a^(1) = (1 - leak) a^(0) + gain (a~ - a^(m))`, open loop
//!    `a^(1) = (1 - gain)(1 - leak) a^(0) + gain a~`; then the history moves one step
//!    (`a^(-k) = a^(-k+1)`, `a^(-1) = a^(0)`) and `a^(0) = a^(1)`.
//!
//! With [`crate::Control::remove_piston`] (the default) the PCG's search directions carry no
//! layer piston and each mirror's mean leaves a^(1) after step 6 ([`crate::solver::piston`]): no sensor
//! sees either, so nothing else would stop them drifting.
//!
//! A bad frame leaves the commands untouched and is reported in the [`StepStatus`]
//! ([`StepOptions::keep_last_iterate`] turns a breakdown into an early stop of a good frame,
//! for offline solves). For a
//! rejected slope the warm-start state is untouched too. A PCG breakdown or a non-finite
//! command resets the warm start (c = r = b_old = 0, a consistent state: r = b - M c for
//! b = 0) so that the next good frame starts cold; the commands hold.

use super::state::{commit, measured, State};
use super::status::{BadFrame, Frame, StepOptions, StepStatus};
use crate::config::{LoopMode, Mode};
use crate::error::{Error, Field};
use crate::executor::Executor;
use crate::plan::Plan;
use crate::reduce::combine;
use crate::solver::least_squares;
use crate::solver::pcg;
use crate::solver::piston;
use crate::solver::system::{fitting, right_hand_side};
use crate::solver::vector::{dot_pair, restart};
use crate::solver::workspace::carve;

impl Plan<'_> {
    /// Finds the first non-finite slope of an active subaperture, in configuration order.
    /// A vector shorter than the configuration's is checked as far as it goes ([`Self::step`]
    /// rejects it first).
    pub fn check_slopes(&self, slopes: &[f32]) -> Option<BadFrame> {
        let cfg = self.config();
        for g in 0..cfg.wfs.len() {
            let offset = cfg.slope_offset(g);
            let own = slopes.get(offset..offset + cfg.wfs[g].slope_len()).unwrap_or(&[]);
            let active = self.operators().active(g);
            for (half, values) in own.chunks_exact(active.len()).enumerate() {
                // Branch-free over chunks of 64 (the common, all-finite case vectorises);
                // the first bad chunk is searched element by element for its first index.
                const CHUNK: usize = 64;
                for (c, (chunk, lit)) in values.chunks(CHUNK).zip(active.chunks(CHUNK)).enumerate() {
                    let bad = chunk.iter().zip(lit).fold(false, |bad, (s, a)| bad | ((*a != 0) & !s.is_finite()));
                    if !bad {
                        continue;
                    }
                    for (i, (s, a)) in chunk.iter().zip(lit).enumerate() {
                        if *a != 0 && !s.is_finite() {
                            return Some(BadFrame::NonFiniteSlope {
                                wfs: g as u32,
                                index: (half * active.len() + c * CHUNK + i) as u32,
                            });
                        }
                    }
                }
            }
        }
        None
    }

    /// One time step of Algorithm 1 (see the module docs). `scratch` has
    /// `layout().scratch_len()` elements; its contents on entry do not matter. A bad frame is
    /// not an error: it is reported in the returned [`StepStatus`].
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] for a slope vector, scratch or state of the wrong length, and
    /// [`Error::PlanMismatch`] for a state made for another plan; nothing is changed then.
    pub fn step<E: Executor>(
        &self,
        exec: &E,
        state: &mut State,
        scratch: &mut [f32],
        slopes: &[f32],
    ) -> Result<StepStatus, Error> {
        self.step_with(exec, state, scratch, slopes, &StepOptions::default())
    }

    /// [`Self::step`] with run-time overrides of the PCG iterations and the loop gain (an
    /// operator changing them between frames), and for offline solves a tolerance and a
    /// breakdown policy ([`StepOptions`]). Out-of-range values are rejected with
    /// `InvalidParameter` naming `step.iterations`, `step.gain` (the ranges of the
    /// configuration's `solver.iterations` and `control.gain`) or `step.tolerance`, before
    /// anything is touched.
    ///
    /// # Errors
    ///
    /// Those of [`Self::step`], and [`Error::InvalidParameter`] for an override out of range.
    pub fn step_with<E: Executor>(
        &self,
        exec: &E,
        state: &mut State,
        scratch: &mut [f32],
        slopes: &[f32],
        options: &StepOptions,
    ) -> Result<StepStatus, Error> {
        let cfg = self.config();
        let layout = self.layout();
        let iterations = options.iterations.unwrap_or(cfg.solver.iterations);
        if iterations == 0 || iterations > crate::config::MAX_ITERATIONS {
            return Err(Error::invalid(Field::of("step", "iterations"), "must be in 1..=10000"));
        }
        let gain = options.gain.unwrap_or(cfg.control.gain);
        if !(gain.is_finite() && gain > 0.0 && gain <= 1.0) {
            return Err(Error::invalid(Field::of("step", "gain"), "must be finite, in (0, 1]"));
        }
        if options.tolerance.is_some_and(|t| !(t.is_finite() && t > 0.0 && t < 1.0)) {
            return Err(Error::invalid(Field::of("step", "tolerance"), "must be finite, in (0, 1)"));
        }
        Error::check_len("slopes", cfg.slope_len(), slopes.len())?;
        Error::check_len("scratch", layout.scratch_len(), scratch.len())?;
        Error::check_len("state", layout.state_len(), state.as_slice().len())?;
        if !state.matches(&layout.state, layout.state_len()) {
            return Err(Error::PlanMismatch { buffer: "state" });
        }
        if let Some(bad) = self.check_slopes(slopes) {
            return Ok(StepStatus::bad(0, bad));
        }

        let operators = self.operators();
        let (mut pcg, mut ws) = carve(cfg, layout, scratch);
        let s = state.parts();
        let commands = match cfg.control.loop_mode {
            LoopMode::Closed => Some(measured(s.commands, s.previous_commands)),
            LoopMode::Open => None,
        };
        right_hand_side(operators, exec, slopes, commands, pcg.z, &mut ws);
        restart(exec, pcg.z, s.rhs, s.residual);

        let tolerance = options.tolerance.unwrap_or(0.0);
        let inverse = self.inverse_preconditioner();
        let (c, r) = (&mut *s.coefficients, &mut *s.residual);
        let info = pcg::solve(operators, inverse, exec, c, r, &mut pcg, &mut ws, iterations, tolerance);
        let mut stopped = None;
        if let Some(breakdown) = info.breakdown {
            if !options.keep_last_iterate {
                state.reset_warm_start();
                return Ok(StepStatus::bad(info.iterations, BadFrame::Breakdown(breakdown)));
            }
            stopped = Some(breakdown);
        }

        match cfg.mode {
            Mode::McaoFit { .. } => {
                least_squares::fit(operators, exec, s.coefficients, s.least_squares_commands, &mut ws)
            }
            _ => fitting(operators, exec, s.coefficients, &mut ws),
        }
        let retain = cfg.control.retain(gain);
        let mut bad_command = None;
        let through = measured(s.commands, s.previous_commands);
        for (m, dm) in ws.dms.iter_mut().enumerate() {
            let offset = cfg.command_offset(m);
            let current = &s.commands[offset..offset + dm.fitted.len()];
            let seen = &through[offset..offset + dm.fitted.len()];
            for (i, ((new, current), seen)) in dm.fitted.iter_mut().zip(current).zip(seen).enumerate() {
                *new = match cfg.control.loop_mode {
                    LoopMode::Closed => retain * *current + gain * (*new - *seen),
                    LoopMode::Open => retain * *current + gain * *new,
                };
                if !new.is_finite() && bad_command.is_none() {
                    bad_command = Some((offset + i) as u32);
                }
            }
        }
        if let Some(index) = bad_command {
            state.reset_warm_start();
            return Ok(StepStatus::bad(info.iterations, BadFrame::NonFiniteCommand { index }));
        }
        if cfg.control.remove_piston {
            for (m, dm) in ws.dms.iter_mut().enumerate() {
                piston::remove_mirror_piston(cfg, m, dm.fitted);
            }
        }

        // Commit: the history one step older (a^(-1) = a^(0)), then a^(0) = a^(1).
        commit(s.commands, s.previous_commands);
        for (m, dm) in ws.dms.iter().enumerate() {
            let offset = cfg.command_offset(m);
            s.commands[offset..offset + dm.fitted.len()].copy_from_slice(dm.fitted);
        }

        let blocks = pcg.dot_partials.len() / 2;
        let (first, second) = pcg.dot_partials.split_at_mut(blocks);
        dot_pair(exec, (&*s.residual, &*s.residual), (&*s.residual, &*s.residual), first, second);
        let residual_norm = libm::sqrtf(combine(first));
        Ok(StepStatus { iterations: info.iterations, residual_norm, frame: Frame::Good, stopped })
    }
}
