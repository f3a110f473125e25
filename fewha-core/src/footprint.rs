//! The static-memory audit: every buffer of a configuration by name, element type, count and
//! bytes, split into plan, state and scratch, with totals. A `const fn`, so a firmware can
//! assert its budget at compile time.
//!
//! The buffers and their names come from the units' region declarations
//! ([`crate::layout`]); a per-unit buffer (one per layer, WFS, DM or direction) is one row
//! with its count summed over the units.

use crate::config::Config;
use crate::error::Error;
use crate::layout::plan::{
    CoefficientTableRegions, IndexRegions, PupilMaskRegions, WeightRegions, WfsMaskRegions, WfsTableRegions,
};
use crate::layout::scratch::{
    DirectionRegions, DmRegions, GridRegions, LayerRegions, LeastSquaresRegions, PcgRegions, WfsRegions,
};
use crate::layout::{Layout, StateRegions};
use crate::reconstructor::Reconstructor;
use core::fmt;

/// What a buffer is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// Built once, immutable.
    Plan,
    /// Carried between steps.
    State,
    /// Reused by every step.
    Scratch,
}

/// One buffer (or the sum of one kind of per-unit buffers).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Buffer {
    /// Name, `class.unit.what`.
    pub name: &'static str,
    /// Plan, state or scratch.
    pub class: Class,
    /// Element type.
    pub element: &'static str,
    /// Elements.
    pub count: usize,
    /// Bytes.
    pub bytes: usize,
}

impl Buffer {
    const EMPTY: Buffer = Buffer { name: "", class: Class::Plan, element: "", count: 0, bytes: 0 };
}

/// Number of entries of a [`Footprint`]: the descriptor (a [`Reconstructor`]: the plan's
/// tables of offsets and the views of its state and scratch) and every declared region.
pub const BUFFERS: usize = 1
    + WeightRegions::COUNT
    + WfsTableRegions::COUNT
    + CoefficientTableRegions::COUNT
    + IndexRegions::COUNT
    + WfsMaskRegions::COUNT
    + PupilMaskRegions::COUNT
    + StateRegions::COUNT
    + PcgRegions::COUNT
    + GridRegions::COUNT
    + LayerRegions::COUNT
    + WfsRegions::COUNT
    + DmRegions::COUNT
    + DirectionRegions::COUNT
    + LeastSquaresRegions::COUNT;

/// Every buffer of a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Footprint {
    /// The buffers, plan first, then state, then scratch.
    pub buffers: [Buffer; BUFFERS],
}

/// Appends the rows of one unit kind to a footprint under construction.
struct Rows {
    buffers: [Buffer; BUFFERS],
    next: usize,
}

impl Rows {
    /// One row per region name, with the element counts `counts` (summed over the units).
    const fn add<const N: usize>(
        &mut self,
        class: Class,
        element: (&'static str, usize),
        names: &[&'static str; N],
        counts: [usize; N],
    ) {
        let mut i = 0;
        while i < N {
            if self.next < BUFFERS {
                let count = counts[i];
                self.buffers[self.next] =
                    Buffer { name: names[i], class, element: element.0, count, bytes: count * element.1 };
                self.next += 1;
            }
            i += 1;
        }
    }
}

/// Element-wise sum of the region lengths of `units`, over the first `n`.
macro_rules! summed {
    ($units:expr, $n:expr, $kind:ty) => {{
        let mut counts = [0usize; <$kind>::COUNT];
        let mut u = 0;
        while u < $n {
            let lens = $units[u].lens();
            let mut i = 0;
            while i < <$kind>::COUNT {
                counts[i] += lens[i];
                i += 1;
            }
            u += 1;
        }
        counts
    }};
}

/// One unit kind's rows: its class, element and per-region counts.
macro_rules! rows {
    ($rows:ident, $class:expr, $kind:ty, $counts:expr) => {
        $rows.add($class, (<$kind>::ELEMENT, <$kind>::ELEMENT_BYTES), &<$kind>::NAMES, $counts)
    };
}

impl Footprint {
    /// The footprint of a configuration.
    ///
    /// # Errors
    ///
    /// The errors of [`Layout::new`].
    pub const fn new(cfg: &Config) -> Result<Footprint, Error> {
        match Layout::new(cfg) {
            Ok(layout) => Ok(Self::of(cfg, &layout)),
            Err(e) => Err(e),
        }
    }

    /// The footprint of a configuration whose layout is `l` (`Layout::new(cfg)`).
    pub const fn of(cfg: &Config, l: &Layout) -> Footprint {
        let (p, w) = (&l.plan, &l.scratch);
        let (n_wfs, n_layers, n_dms) = (cfg.wfs.len(), cfg.layers.len(), cfg.dms.len());
        let n_directions = cfg.fit_directions().len();
        let mut rows = Rows { buffers: [Buffer::EMPTY; BUFFERS], next: 1 };
        rows.buffers[0] = Buffer {
            name: "plan.descriptor",
            class: Class::Plan,
            element: "Reconstructor",
            count: 1,
            bytes: core::mem::size_of::<Reconstructor>(),
        };
        use Class::{Plan as P, Scratch as W, State as S};
        rows!(rows, P, WeightRegions, p.weights.lens());
        rows!(rows, P, WfsTableRegions, summed!(p.wfs_tables, n_wfs, WfsTableRegions));
        rows!(rows, P, CoefficientTableRegions, p.coefficient_tables.lens());
        rows!(rows, P, IndexRegions, p.indices.lens());
        rows!(rows, P, WfsMaskRegions, summed!(p.wfs_masks, n_wfs, WfsMaskRegions));
        rows!(rows, P, PupilMaskRegions, p.pupil.lens());
        rows!(rows, S, StateRegions, l.state.lens());
        rows!(rows, W, PcgRegions, w.pcg.lens());
        rows!(rows, W, GridRegions, w.grids.lens());
        rows!(rows, W, LayerRegions, summed!(w.layers, n_layers, LayerRegions));
        rows!(rows, W, WfsRegions, summed!(w.wfs, n_wfs, WfsRegions));
        rows!(rows, W, DmRegions, summed!(w.dms, n_dms, DmRegions));
        rows!(rows, W, DirectionRegions, summed!(w.directions, n_directions, DirectionRegions));
        rows!(rows, W, LeastSquaresRegions, w.least_squares.lens());
        Footprint { buffers: rows.buffers }
    }

    /// Total bytes of one class.
    pub const fn total(&self, class: Class) -> usize {
        let mut total = 0;
        let mut i = 0;
        while i < BUFFERS {
            let b = &self.buffers[i];
            if b.class as u8 == class as u8 {
                total += b.bytes;
            }
            i += 1;
        }
        total
    }

    /// Total bytes of everything.
    pub const fn total_bytes(&self) -> usize {
        self.total(Class::Plan) + self.total(Class::State) + self.total(Class::Scratch)
    }
}

impl fmt::Display for Footprint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{:<40} {:>5} {:>10} {:>12}", "buffer", "type", "count", "bytes")?;
        for class in [Class::Plan, Class::State, Class::Scratch] {
            for b in self.buffers.iter().filter(|b| b.class == class) {
                writeln!(f, "{:<40} {:>5} {:>10} {:>12}", b.name, b.element, b.count, b.bytes)?;
            }
            writeln!(f, "{:<40} {:>5} {:>10} {:>12}", "  total", "", "", self.total(class))?;
        }
        write!(f, "{:<40} {:>5} {:>10} {:>12}", "all", "", "", self.total_bytes())
    }
}
