//! The plan: everything precomputed from a validated configuration, immutable afterwards.
//!
//! [`Plan::new`] validates the configuration, builds its [`Operators`] (the operator tables
//! of [`crate::tables`]: the pupil illumination of every sensor, the separable interpolation
//! tables for every (WFS, layer), (WFS, DM) and fitted (DM, layer) pair, alpha and alpha D),
//! then probes the solver's data term on those tables for the preconditioner J. It writes
//! only into the caller's [`PlanStorage`] and scratch; the resulting [`Plan`] borrows the
//! storage immutably and is shared by every executor and thread. A `Plan` exists only
//! complete: the probe works on the tables, never on a plan without J.
//!
//! The plan sits above the solver (its probe applies the solver's phases) and below the
//! reconstructor (whose step runs the solver with the plan's tables and J).

pub mod preconditioner;

use crate::config::Config;
use crate::error::Error;
use crate::layout::Layout;
use crate::tables::{BlockConstants, Operators};

/// The caller's storage for a plan: three arenas of [`Layout::plan_f32_len`],
/// [`Layout::plan_u32_len`] and [`Layout::plan_u8_len`] elements.
pub struct PlanStorage<'a> {
    /// Weights, scales, alpha D, J^-1.
    pub f32s: &'a mut [f32],
    /// Interpolation indices.
    pub u32s: &'a mut [u32],
    /// Masks.
    pub u8s: &'a mut [u8],
}

/// The immutable, validated plan of a reconstructor: its operators and the preconditioner.
#[derive(Clone, Copy, Debug)]
pub struct Plan<'a> {
    operators: Operators<'a>,
    inverse_preconditioner: &'a [f32],
}

impl<'a> Plan<'a> {
    /// Builds the plan of `config` in `storage`, using `scratch` (of
    /// [`Layout::scratch_len`] elements) for the preconditioner's probing.
    ///
    /// # Errors
    ///
    /// - [`Error::InvalidParameter`] naming the first invalid field of `config`
    ///   ([`Config::validate`]), a WFS with no active subaperture, or a regularisation whose
    ///   alpha D is not a normal f32;
    /// - [`Error::FootprintOutsideGrid`] when a sensor's or mirror's footprint leaves a layer
    ///   grid;
    /// - [`Error::BufferLength`] when an arena of `storage` or `scratch` does not have the
    ///   layout's length.
    pub fn new(config: Config<'a>, storage: PlanStorage<'a>, scratch: &mut [f32]) -> Result<Self, Error> {
        config.validate()?;
        let layout = Layout::new(&config)?;
        Error::check_len("plan.f32", layout.plan_f32_len(), storage.f32s.len())?;
        Error::check_len("plan.u32", layout.plan_u32_len(), storage.u32s.len())?;
        Error::check_len("plan.u8", layout.plan_u8_len(), storage.u8s.len())?;
        Error::check_len("scratch", layout.scratch_len(), scratch.len())?;

        let split = layout.plan.coefficient_tables.inverse_preconditioner.start();
        let (tables, inverse_preconditioner) = storage.f32s.split_at_mut(split);
        let operators = Operators::build(config, layout, tables, storage.u32s, storage.u8s)?;
        preconditioner::probe(&operators, scratch, inverse_preconditioner);
        Ok(Plan { operators, inverse_preconditioner })
    }

    /// The operator tables (the system operator's view of the plan).
    pub fn operators(&self) -> &Operators<'a> {
        &self.operators
    }

    /// The configuration.
    pub fn config(&self) -> &Config<'a> {
        self.operators.config()
    }

    /// The buffer layout.
    pub fn layout(&self) -> &Layout {
        self.operators.layout()
    }

    /// The prior weight alpha in use.
    pub fn alpha(&self) -> f32 {
        self.operators.alpha()
    }

    /// Active subapertures of WFS g (0 for a WFS that does not exist).
    pub fn active_count(&self, g: usize) -> u32 {
        self.operators.active_count(g)
    }

    /// J^-1, constant on every Mallat block ([`BlockConstants`]).
    pub fn inverse_preconditioner(&self) -> BlockConstants<'_> {
        BlockConstants::new(self.config(), self.inverse_preconditioner)
    }
}
