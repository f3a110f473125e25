//! What one step reports: [`StepStatus`] with its [`Frame`] verdict, and the run-time
//! overrides a step accepts ([`StepOptions`]).

use crate::solver::pcg::Breakdown;

/// Run-time overrides of one step ([`crate::Plan::step_with`]); `None` keeps the
/// configuration's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOptions {
    /// PCG iterations of this step.
    pub iterations: Option<u32>,
    /// Loop gain of this step.
    pub gain: Option<f32>,
    /// For offline solves: stop the PCG, converged, once its preconditioned residual
    /// `sqrt((r, J^-1 r))` is at most this fraction (in (0, 1)) of the first iteration's.
    pub tolerance: Option<f32>,
    /// For offline solves run far past convergence: a PCG breakdown ends the PCG with the
    /// last good iterate (the failing iteration touched neither c nor r) and the step finishes
    /// as a good frame, the breakdown reported in [`StepStatus::stopped`]. Off (the real-time
    /// default): a breakdown is a bad frame and resets the warm start.
    pub keep_last_iterate: bool,
}

/// Why a frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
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

/// Readable text for logs and error messages; sensors and indices are numbered from 1, as in
/// the tables the host prints.
impl core::fmt::Display for BadFrame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BadFrame::NonFiniteSlope { wfs, index } => {
                write!(f, "slope {} of sensor {} is not finite (NaN or infinite)", index + 1, wfs + 1)
            }
            BadFrame::Breakdown(Breakdown::NonFinite { iteration }) => {
                write!(f, "the PCG broke down at iteration {}: a step quantity was not finite", iteration + 1)
            }
            BadFrame::Breakdown(Breakdown::NonPositive { iteration }) => {
                write!(f, "the PCG broke down at iteration {}: a curvature was not positive", iteration + 1)
            }
            BadFrame::NonFiniteCommand { index } => write!(f, "command {} came out not finite", index + 1),
        }
    }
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
    /// A breakdown that ended a good frame's PCG early ([`StepOptions::keep_last_iterate`]).
    pub stopped: Option<Breakdown>,
}

impl StepStatus {
    /// Whether the frame was rejected.
    pub fn is_bad(&self) -> bool {
        matches!(self.frame, Frame::Bad(_))
    }

    pub(crate) fn bad(iterations: u32, reason: BadFrame) -> Self {
        Self { iterations, residual_norm: f32::NAN, frame: Frame::Bad(reason), stopped: None }
    }
}
