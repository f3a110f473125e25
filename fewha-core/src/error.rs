//! Errors as values: every configuration or buffer problem names the offending field.

use core::fmt;

/// Where in the configuration a problem is: a section, an optional index, and a field name,
/// displayed as `wfs[2].noise_sigma`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// The section: `telescope`, `wfs`, `layers`, `dms`, `mode`, `solver`, `control`.
    pub section: &'static str,
    /// The element index in a list section.
    pub index: Option<usize>,
    /// The field's name.
    pub name: &'static str,
}

impl Field {
    /// A field of a section that is not a list.
    pub const fn of(section: &'static str, name: &'static str) -> Self {
        Self { section, index: None, name }
    }

    /// A field of element `index` of a list section.
    pub const fn at(section: &'static str, index: usize, name: &'static str) -> Self {
        Self { section, index: Some(index), name }
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.index {
            Some(i) => write!(f, "{}[{}].{}", self.section, i, self.name),
            None => write!(f, "{}.{}", self.section, self.name),
        }
    }
}

/// A grid that another grid is interpolated from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Grid {
    /// Reconstructed layer l.
    Layer(usize),
    /// Deformable mirror m.
    Dm(usize),
}

/// A grid that is interpolated onto.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Target {
    /// The finite-element node grid of WFS g.
    Wfs(usize),
    /// The actuator grid of DM m (fitting).
    Dm(usize),
    /// The pupil grid of optimisation direction t (least-squares fitting).
    FitDirection(usize),
}

/// Everything that can be wrong with a configuration or with the buffers handed in.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is out of its valid range.
    InvalidParameter {
        /// The offending field.
        field: Field,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// A footprint does not fit inside the grid it is interpolated from (with one point of
    /// margin; there is no wrap-around).
    FootprintOutsideGrid {
        /// The grid that is too small.
        source: Grid,
        /// Whose footprint does not fit.
        target: Target,
        /// Farthest footprint coordinate from the grid centre, metres.
        extent: f32,
        /// Largest usable coordinate of the grid (one point of margin), metres.
        limit: f32,
    },
    /// A caller-supplied buffer has the wrong length.
    BufferLength {
        /// Which buffer.
        buffer: &'static str,
        /// The length the configuration needs.
        expected: usize,
        /// The length handed in.
        found: usize,
    },
    /// The state or scratch handed to a step was made for another plan.
    PlanMismatch {
        /// Which buffer.
        buffer: &'static str,
    },
}

impl Error {
    /// An [`Error::InvalidParameter`].
    pub const fn invalid(field: Field, reason: &'static str) -> Self {
        Error::InvalidParameter { field, reason }
    }

    /// Checks a buffer length.
    #[inline]
    pub fn check_len(buffer: &'static str, expected: usize, found: usize) -> Result<(), Error> {
        if expected == found {
            Ok(())
        } else {
            Err(length_error(buffer, expected, found))
        }
    }
}

#[cold]
#[inline(never)]
fn length_error(buffer: &'static str, expected: usize, found: usize) -> Error {
    Error::BufferLength { buffer, expected, found }
}

impl fmt::Display for Grid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Grid::Layer(l) => write!(f, "layer {l}"),
            Grid::Dm(m) => write!(f, "DM {m}"),
        }
    }
}

impl fmt::Display for Target {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Target::Wfs(g) => write!(f, "WFS {g}"),
            Target::Dm(m) => write!(f, "the actuators of DM {m}"),
            Target::FitDirection(t) => write!(f, "the pupil grid of optimisation direction {t}"),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidParameter { field, reason } => write!(f, "{field}: {reason}"),
            Error::FootprintOutsideGrid { source, target, extent, limit } => write!(
                f,
                "the footprint of {target} on {source} reaches {extent:.3} m from the centre, \
                 beyond the grid's usable half-width {limit:.3} m (enlarge the grid or its spacing)"
            ),
            Error::BufferLength { buffer, expected, found } => {
                write!(f, "buffer `{buffer}` has length {found}, the configuration needs {expected}")
            }
            Error::PlanMismatch { buffer } => {
                write!(f, "buffer `{buffer}` was made for another plan")
            }
        }
    }
}

impl core::error::Error for Error {}
