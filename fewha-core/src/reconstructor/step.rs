//! The reconstruction step of the paper's Algorithm 1, over caller-supplied state.
//!
//! One [`Plan::step`] takes the slope vector measured between the previous two steps and
//! returns the new mirror commands in the [`State`]:
//!
//! 1. reject the frame if a slope of an active subaperture is not finite (inactive ones are
//!    never read, so a NaN there changes nothing);
//! 2. closed loop: pseudo-open-loop slopes `s + Gamma P^DM a^(-1)` (two-step delay: the
//!    slopes were measured through a^(-1));
//! 3. `b = W A^T C^-1 s`; warm restart `r = (b - b_old) + r`, `b_old = b`;
//! 4. the PCG from the previous c;
//! 5. fitting `a~ = F W^T c` (for MCAO with L > M, the least-squares fit over the
//!    optimisation directions, warm-started: [`crate::solver::least_squares`]);
//! 6. control: closed loop `a^(1) = a^(0) + gain (a~ - a^(-1))`, open loop
//!    `a^(1) = (1 - gain) a^(0) + gain a~`; then `a^(-1) = a^(0)`, `a^(0) = a^(1)`.
//!
//! A bad frame leaves the commands untouched and is reported in the [`StepStatus`]. For a
//! rejected slope the warm-start state is untouched too. A PCG breakdown or a non-finite
//! command resets the warm start (c = r = b_old = 0, a consistent state: r = b - M c for
//! b = 0) so that the next good frame starts cold; the commands hold.

use crate::arena::Carver;
use crate::config::{LoopMode, Mode};
use crate::error::Error;
use crate::executor::Executor;
use crate::layout::{Layout, Region};
use crate::plan::Plan;
use crate::reduce::combine;
use crate::solver::least_squares;
use crate::solver::pcg::{self, Breakdown};
use crate::solver::system::{apply_system, fit, right_hand_side};
use crate::solver::vector::{dot_pair, restart};
use crate::solver::workspace::carve;

/// The carried state of a reconstructor: c, r, b_old, a^(0), a^(-1) in one caller buffer of
/// `Layout::state_len` elements.
pub struct State<'a> {
    buffer: &'a mut [f32],
    layout: StateLayout,
}

#[derive(Clone, Copy, Debug)]
struct StateLayout {
    coefficients: Region,
    residual: Region,
    rhs: Region,
    commands: Region,
    previous_commands: Region,
    fit_commands: Region,
}

impl StateLayout {
    fn of(layout: &Layout) -> Self {
        Self {
            coefficients: layout.coefficients,
            residual: layout.residual,
            rhs: layout.rhs,
            commands: layout.commands,
            previous_commands: layout.previous_commands,
            fit_commands: layout.fit_commands,
        }
    }
}

/// The state's regions, carved.
struct StateParts<'b> {
    c: &'b mut [f32],
    r: &'b mut [f32],
    b: &'b mut [f32],
    a0: &'b mut [f32],
    a1: &'b mut [f32],
    fit: &'b mut [f32],
}

impl<'a> State<'a> {
    /// Takes `buffer` (of `plan.layout().state_len` elements) as the state of `plan` and
    /// resets it: zero coefficients, residual, right-hand side and commands.
    pub fn new(plan: &Plan, buffer: &'a mut [f32]) -> Result<Self, Error> {
        Error::check_len("state", plan.layout().state_len, buffer.len())?;
        let mut state = Self { buffer, layout: StateLayout::of(plan.layout()) };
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
        p.c.fill(0.0);
        p.r.fill(0.0);
        p.b.fill(0.0);
        p.fit.fill(0.0);
    }

    /// The latest mirror commands a^(0) (DM after DM, row-major).
    pub fn commands(&self) -> &[f32] {
        crate::arena::region(self.buffer, self.layout.commands)
    }

    /// The commands before, a^(-1).
    pub fn previous_commands(&self) -> &[f32] {
        crate::arena::region(self.buffer, self.layout.previous_commands)
    }

    /// The wavelet coefficients c of the latest solve.
    pub fn coefficients(&self) -> &[f32] {
        crate::arena::region(self.buffer, self.layout.coefficients)
    }

    /// The carried PCG residual r.
    pub fn residual(&self) -> &[f32] {
        crate::arena::region(self.buffer, self.layout.residual)
    }

    /// The right-hand side b of the latest step.
    pub fn rhs(&self) -> &[f32] {
        crate::arena::region(self.buffer, self.layout.rhs)
    }

    /// The whole state buffer (for hashing and checkpoints).
    pub fn as_slice(&self) -> &[f32] {
        self.buffer
    }

    fn parts(&mut self) -> StateParts<'_> {
        let l = self.layout;
        let mut carver = Carver::new(&mut *self.buffer);
        StateParts {
            c: carver.take(l.coefficients),
            r: carver.take(l.residual),
            b: carver.take(l.rhs),
            a0: carver.take(l.commands),
            a1: carver.take(l.previous_commands),
            fit: carver.take(l.fit_commands),
        }
    }
}

/// Run-time overrides of one step ([`Plan::step_with`]); `None` keeps the configuration's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOptions {
    /// PCG iterations of this step.
    pub iterations: Option<u32>,
    /// Loop gain of this step.
    pub gain: Option<f32>,
}

/// Why a frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BadFrame {
    /// A slope of an active subaperture was NaN or infinite; nothing was changed.
    NonFiniteSlope {
        /// The sensor.
        wfs: u32,
        /// Index in that sensor's slope vector (x slopes first, then y).
        index: u32,
    },
    /// The PCG broke down; the warm start was reset, the commands hold.
    Breakdown(Breakdown),
    /// A new command was not finite; the warm start was reset, the commands hold.
    NonFiniteCommand {
        /// Index in the command vector.
        index: u32,
    },
}

/// Whether the frame was used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame {
    /// New commands were computed.
    Good,
    /// The frame was rejected and the commands hold.
    Bad(BadFrame),
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepStatus {
    /// PCG iterations run.
    pub iterations: u32,
    /// Norm of the carried residual after the solve (NaN when no solve ran).
    pub residual_norm: f32,
    /// Good, or bad and why.
    pub frame: Frame,
}

impl StepStatus {
    /// Whether the frame was rejected.
    pub fn is_bad(&self) -> bool {
        matches!(self.frame, Frame::Bad(_))
    }

    fn bad(iterations: u32, reason: BadFrame) -> Self {
        Self { iterations, residual_norm: f32::NAN, frame: Frame::Bad(reason) }
    }
}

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
        Error::check_len("scratch", layout.scratch_len, scratch.len())?;
        if state.layout.commands != layout.commands || state.buffer.len() != layout.state_len {
            return Err(Error::PlanMismatch { buffer: "state" });
        }
        let (pcg, mut ws) = carve(layout, cfg.layers.len(), cfg.wfs.len(), cfg.dms.len(), scratch);
        let (c, r, b) = (state.coefficients(), state.residual(), state.rhs());
        apply_system(self, exec, c, pcg.mz, &mut ws);
        // z = (b - M c) - r, then ||z|| / ||b|| with the core's sums.
        for (((z, b), mc), r) in pcg.z.iter_mut().zip(b).zip(pcg.mz.iter()).zip(r) {
            *z = (*b - *mc) - *r;
        }
        let blocks = pcg.partials.len() / 2;
        let (first, second) = pcg.partials.split_at_mut(blocks);
        dot_pair(exec, (&*pcg.z, &*pcg.z), (b, b), first, second);
        let (drift, norm) = (combine(first), combine(second));
        Ok(if norm == 0.0 { 0.0 } else { libm::sqrtf(drift) / libm::sqrtf(norm) })
    }

    /// Finds the first non-finite slope of an active subaperture, in configuration order.
    /// A vector shorter than the configuration's is checked as far as it goes ([`Self::step`]
    /// rejects it first).
    pub fn check_slopes(&self, slopes: &[f32]) -> Option<BadFrame> {
        let cfg = self.config();
        for g in 0..cfg.wfs.len() {
            let offset = cfg.slope_offset(g);
            let own = slopes.get(offset..offset + cfg.wfs[g].slope_len()).unwrap_or(&[]);
            let active = self.active(g);
            for (half, values) in own.chunks_exact(active.len()).enumerate() {
                for (i, (s, a)) in values.iter().zip(active).enumerate() {
                    if *a != 0 && !s.is_finite() {
                        return Some(BadFrame::NonFiniteSlope {
                            wfs: g as u32,
                            index: (half * active.len() + i) as u32,
                        });
                    }
                }
            }
        }
        None
    }

    /// One time step of Algorithm 1 (see the module docs). `scratch` has
    /// `layout().scratch_len` elements; its contents on entry do not matter.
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
    /// operator changing them between frames). Out-of-range values are rejected with
    /// `InvalidParameter` naming `step.iterations` or `step.gain` (the ranges of the
    /// configuration's `solver.iterations` and `control.gain`), before anything is touched.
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
            return Err(Error::invalid(crate::error::Field::of("step", "iterations"), "must be in 1..=10000"));
        }
        let gain = options.gain.unwrap_or(cfg.control.gain);
        if !(gain.is_finite() && gain > 0.0 && gain <= 1.0) {
            return Err(Error::invalid(crate::error::Field::of("step", "gain"), "must be finite, in (0, 1]"));
        }
        Error::check_len("slopes", cfg.slope_len(), slopes.len())?;
        Error::check_len("scratch", layout.scratch_len, scratch.len())?;
        Error::check_len("state", layout.state_len, state.buffer.len())?;
        if state.layout.commands != layout.commands {
            return Err(Error::PlanMismatch { buffer: "state" });
        }
        if let Some(bad) = self.check_slopes(slopes) {
            return Ok(StepStatus::bad(0, bad));
        }

        let (mut pcg, mut ws) = carve(layout, cfg.layers.len(), cfg.wfs.len(), cfg.dms.len(), scratch);
        let s = state.parts();
        let commands = match cfg.control.loop_mode {
            LoopMode::Closed => Some(&*s.a1),
            LoopMode::Open => None,
        };
        right_hand_side(self, exec, slopes, commands, pcg.z, &mut ws);
        restart(exec, pcg.z, s.b, s.r);

        let info = pcg::solve(self, exec, s.c, s.r, &mut pcg, &mut ws, iterations);
        if let Some(breakdown) = info.breakdown {
            state.reset_warm_start();
            return Ok(StepStatus::bad(info.iterations, BadFrame::Breakdown(breakdown)));
        }

        match cfg.mode {
            Mode::McaoFit { .. } => least_squares::fit(self, exec, s.c, s.fit, &mut ws),
            _ => fit(self, exec, s.c, &mut ws),
        }
        let keep = 1.0 - gain;
        let mut bad_command = None;
        for (m, dm) in ws.dms.iter_mut().enumerate() {
            let offset = cfg.command_offset(m);
            let a0 = &s.a0[offset..offset + dm.fit.len()];
            let am1 = &s.a1[offset..offset + dm.fit.len()];
            for (i, ((new, a0), am1)) in dm.fit.iter_mut().zip(a0).zip(am1).enumerate() {
                *new = match cfg.control.loop_mode {
                    LoopMode::Closed => *a0 + gain * (*new - *am1),
                    LoopMode::Open => keep * *a0 + gain * *new,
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

        // Commit: a^(-1) = a^(0), a^(0) = a^(1).
        s.a1.copy_from_slice(s.a0);
        for (m, dm) in ws.dms.iter().enumerate() {
            let offset = cfg.command_offset(m);
            s.a0[offset..offset + dm.fit.len()].copy_from_slice(dm.fit);
        }

        let blocks = pcg.partials.len() / 2;
        let (first, second) = pcg.partials.split_at_mut(blocks);
        dot_pair(exec, (&*s.r, &*s.r), (&*s.r, &*s.r), first, second);
        let residual_norm = libm::sqrtf(combine(first));
        Ok(StepStatus { iterations: info.iterations, residual_norm, frame: Frame::Good })
    }
}
