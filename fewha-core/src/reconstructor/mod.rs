//! The reconstructor: a plan, its state and the step scratch bound in one object, the shape
//! of a real-time loop's `step(&mut self, exec, slopes)`.
//!
//! - [`Reconstructor`] borrows the five arenas (from [`Arenas`] in static memory, or from
//!   any caller buffers through [`Buffers`]);
//! - [`Arenas`] owns the five arenas, sized at compile time by const generics from a `const`
//!   [`Layout`], so a firmware's static reconstructor is a few lines;
//! - [`Reconstruct`] is what every executor's reconstructor (this one, the host's thread pool,
//!   the GPU's) offers a loop that only steps and reads commands.
//!
//! The step itself is [`Plan::step`] (in `step.rs`), what a caller measures besides it
//! [`Plan::residual_drift`] and [`Plan::right_hand_side`] (in `monitor.rs`); the state is
//! [`State`].

mod forward;
mod monitor;
mod state;
mod status;
mod step;

pub use state::State;
pub use status::{BadFrame, Frame, StepOptions, StepStatus};

use crate::config::Config;
use crate::error::Error;
use crate::executor::Executor;
use crate::plan::{Plan, PlanStorage};
#[cfg(doc)]
use crate::Layout;

/// The five caller-supplied arenas of a reconstructor, of the lengths of its [`Layout`].
pub struct Buffers<'a> {
    /// Plan f32 arena ([`Layout::plan_f32_len`]).
    pub plan_f32: &'a mut [f32],
    /// Plan u32 arena ([`Layout::plan_u32_len`]).
    pub plan_u32: &'a mut [u32],
    /// Plan u8 arena ([`Layout::plan_u8_len`]).
    pub plan_u8: &'a mut [u8],
    /// State arena ([`Layout::state_len`]).
    pub state: &'a mut [f32],
    /// Scratch arena ([`Layout::scratch_len`]).
    pub scratch: &'a mut [f32],
}

/// A plan with its state and scratch: one time step per [`Reconstructor::step`].
pub struct Reconstructor<'a> {
    plan: Plan<'a>,
    state: State<'a>,
    scratch: &'a mut [f32],
}

impl<'a> Reconstructor<'a> {
    /// Builds the plan of `config` in `buffers` and starts from a zero state.
    ///
    /// # Errors
    ///
    /// Those of [`Plan::new`] and [`State::new`]: an invalid configuration (the field named)
    /// or an arena of the wrong length.
    pub fn new(config: Config<'a>, buffers: Buffers<'a>) -> Result<Self, Error> {
        let storage = PlanStorage { f32s: buffers.plan_f32, u32s: buffers.plan_u32, u8s: buffers.plan_u8 };
        let plan = Plan::new(config, storage, buffers.scratch)?;
        Self::from_plan(plan, buffers.state, buffers.scratch)
    }

    /// A reconstructor of an existing plan with a zero state in `state` and `scratch`.
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] when `state` or `scratch` does not have the plan layout's length.
    pub fn from_plan(plan: Plan<'a>, state: &'a mut [f32], scratch: &'a mut [f32]) -> Result<Self, Error> {
        Error::check_len("scratch", plan.layout().scratch_len(), scratch.len())?;
        let state = State::new(&plan, state)?;
        Ok(Self { plan, state, scratch })
    }

    /// One time step with the slope vector `slopes` (all sensors, x then y slopes each); the
    /// new commands are [`Self::commands`]. A bad frame is a [`StepStatus`], not an error.
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] for a slope vector of the wrong length (nothing changes).
    pub fn step<E: Executor>(&mut self, exec: &E, slopes: &[f32]) -> Result<StepStatus, Error> {
        self.plan.step(exec, &mut self.state, self.scratch, slopes)
    }

    /// [`Self::step`] with run-time overrides of the PCG iterations and the loop gain.
    ///
    /// # Errors
    ///
    /// Those of [`Self::step`], and [`Error::InvalidParameter`] naming `step.iterations` or
    /// `step.gain` for an override out of range (nothing changes).
    pub fn step_with<E: Executor>(
        &mut self,
        exec: &E,
        slopes: &[f32],
        options: &StepOptions,
    ) -> Result<StepStatus, Error> {
        self.plan.step_with(exec, &mut self.state, self.scratch, slopes, options)
    }

    /// The latest mirror commands a^(0) (DM after DM, row-major).
    pub fn commands(&self) -> &[f32] {
        self.state.commands()
    }

    /// The plan.
    pub fn plan(&self) -> &Plan<'a> {
        &self.plan
    }

    /// The carried state.
    pub fn state(&self) -> &State<'a> {
        &self.state
    }

    /// The carried state, for a caller that restores or inspects it between steps.
    pub fn state_mut(&mut self) -> &mut State<'a> {
        &mut self.state
    }

    /// The plan, the state and the scratch at once, for a caller that drives
    /// [`Plan::step`] itself.
    pub fn parts(&mut self) -> (&Plan<'a>, &mut State<'a>, &mut [f32]) {
        (&self.plan, &mut self.state, self.scratch)
    }

    /// A cold start with flat mirrors.
    pub fn reset(&mut self) {
        self.state.reset();
    }

    /// The drift of the carried PCG residual from the true one ([`Plan::residual_drift`]).
    ///
    /// # Errors
    ///
    /// None in practice: the state and scratch were checked when the reconstructor was made.
    pub fn residual_drift<E: Executor>(&mut self, exec: &E) -> Result<f32, Error> {
        self.plan.residual_drift(exec, &self.state, self.scratch)
    }

    /// The right-hand side b that the next step forms from `slopes`, into `b`
    /// ([`Plan::right_hand_side`] with this reconstructor's state and scratch).
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] for slopes or `b` of the wrong length (nothing is written).
    pub fn right_hand_side<E: Executor>(&mut self, exec: &E, slopes: &[f32], b: &mut [f32]) -> Result<(), Error> {
        self.plan.right_hand_side(exec, &self.state, slopes, b, self.scratch)
    }

    /// This reconstructor with its steps run on `exec`, as a [`Reconstruct`].
    pub fn on<'r, E: Executor>(&'r mut self, exec: &'r E) -> OnExecutor<'r, 'a, E> {
        OnExecutor { reconstructor: self, exec }
    }
}

/// What a real-time loop needs of a reconstructor, whichever executor runs it.
pub trait Reconstruct {
    /// The error of a step.
    type Error;

    /// One time step with the slope vector `slopes`; bad frames are reported in the status.
    ///
    /// # Errors
    ///
    /// The implementation's: a slope vector of the wrong length, a device failure.
    fn step(&mut self, slopes: &[f32]) -> Result<StepStatus, Self::Error>;

    /// The latest mirror commands (DM after DM, row-major).
    fn commands(&self) -> &[f32];

    /// A cold start with flat mirrors.
    fn reset(&mut self);
}

/// A [`Reconstructor`] bound to the executor its steps run on ([`Reconstructor::on`]).
pub struct OnExecutor<'r, 'a, E> {
    reconstructor: &'r mut Reconstructor<'a>,
    exec: &'r E,
}

impl<E: Executor> Reconstruct for OnExecutor<'_, '_, E> {
    type Error = Error;

    fn step(&mut self, slopes: &[f32]) -> Result<StepStatus, Error> {
        self.reconstructor.step(self.exec, slopes)
    }

    fn commands(&self) -> &[f32] {
        self.reconstructor.commands()
    }

    fn reset(&mut self) {
        self.reconstructor.reset();
    }
}

/// The five arenas of a reconstructor as arrays, sized by const generics: for static memory
/// (`F`, `U`, `B`, `S`, `W`: [`Layout::plan_f32_len`], [`Layout::plan_u32_len`],
/// [`Layout::plan_u8_len`], [`Layout::state_len`], [`Layout::scratch_len`] of a `const`
/// layout; the [`arenas!`](crate::arenas) macro names the type). [`Arenas::reconstructor`]
/// checks the sizes against the configuration.
pub struct Arenas<const F: usize, const U: usize, const B: usize, const S: usize, const W: usize> {
    plan_f32: [f32; F],
    plan_u32: [u32; U],
    plan_u8: [u8; B],
    state: [f32; S],
    scratch: [f32; W],
}

impl<const F: usize, const U: usize, const B: usize, const S: usize, const W: usize> Arenas<F, U, B, S, W> {
    /// Zeroed arenas (`const`, so a `static` lives in `.bss`).
    pub const fn new() -> Self {
        Self { plan_f32: [0.0; F], plan_u32: [0; U], plan_u8: [0; B], state: [0.0; S], scratch: [0.0; W] }
    }

    /// Builds the reconstructor of `config` in these arenas.
    ///
    /// # Errors
    ///
    /// Those of [`Reconstructor::new`]; [`Error::BufferLength`] names the arena whose size
    /// does not match the configuration's layout.
    pub fn reconstructor<'a>(&'a mut self, config: Config<'a>) -> Result<Reconstructor<'a>, Error> {
        Reconstructor::new(
            config,
            Buffers {
                plan_f32: &mut self.plan_f32,
                plan_u32: &mut self.plan_u32,
                plan_u8: &mut self.plan_u8,
                state: &mut self.state,
                scratch: &mut self.scratch,
            },
        )
    }
}

impl<const F: usize, const U: usize, const B: usize, const S: usize, const W: usize> Default for Arenas<F, U, B, S, W> {
    fn default() -> Self {
        Self::new()
    }
}

/// The [`Arenas`] type of a `const` [`Layout`]: `type MyArenas = fewha_core::arenas!(LAYOUT);`.
#[macro_export]
macro_rules! arenas {
    ($layout:expr) => {
        $crate::Arenas<
            { $layout.plan_f32_len() },
            { $layout.plan_u32_len() },
            { $layout.plan_u8_len() },
            { $layout.state_len() },
            { $layout.scratch_len() },
        >
    };
}
