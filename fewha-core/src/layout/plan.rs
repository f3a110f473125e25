//! The three plan arenas: interpolation tables (f32 weights, u32 indices), per-WFS tables and
//! masks, the per-block prior and preconditioner, the least-squares pupil mask.
//!
//! An interpolation axis table of `n` entries occupies `n` indices in the u32 arena at its
//! entry offset `o`, its first weights at `o` and its second weights at `entries + o` in the
//! plan f32 arena. The tables of one unit are contiguous, so [`AxisTables`] keeps one entry
//! offset per unit and derives the offset of each pair from it.

use super::{min, Cursor, Error};
use crate::config::{Config, MAX_DMS, MAX_WFS};

crate::regions! {
    /// The two weights of every interpolation-table entry (the first regions of the plan f32
    /// arena).
    pub struct WeightRegions => WeightTables<f32>, "plan", (entries: usize) {
        /// Weight of the lower neighbour of every entry.
        interpolation_weight_lower = entries,
        /// Weight of the upper neighbour of every entry.
        interpolation_weight_upper = entries,
    }
}

crate::regions! {
    /// The interpolation indices (the plan u32 arena).
    pub struct IndexRegions => IndexTables<u32>, "plan", (entries: usize) {
        /// Lower neighbour of every interpolation-table entry.
        interpolation_index = entries,
    }
}

crate::regions! {
    /// The f32 tables of one WFS.
    pub struct WfsTableRegions => WfsTables<f32>, "plan.wfs", (subapertures: usize, blocks: bool) {
        /// The slope scale k / (illuminated cells) of each subaperture, 0 if inactive.
        subaperture_scale = subapertures,
        /// The 2 x 2 inverse noise covariance of each subaperture as `[a, b, c]`
        /// (`[[a, b], [b, c]]`), then `(T^T B T)^-1` as `[g00, g01, g11]` (the exact MAP
        /// weight of a tip-tilt-blind sensor); empty for a round spot without given
        /// covariances.
        noise_blocks = if blocks { 3 * subapertures + 3 } else { 0 },
    }
}

crate::regions! {
    /// The per-block tables of the coefficient vector (after the WFS tables in the plan f32
    /// arena): per layer one row of values per row band (`plan::BlockConstants`).
    pub struct CoefficientTableRegions => CoefficientTables<f32>, "plan", (band_rows: usize) {
        /// alpha D by row band.
        alpha_prior = band_rows,
        /// J^-1 by row band.
        inverse_preconditioner = band_rows,
    }
}

crate::regions! {
    /// The masks of one WFS (plan u8 arena).
    pub struct WfsMaskRegions => WfsMasks<u8>, "plan.wfs", (subapertures: usize, fine_cells: usize) {
        /// 1 for an active subaperture (n_s^2).
        active = subapertures,
        /// 1 for an illuminated fine cell ((k n_s)^2).
        illuminated = fine_cells,
    }
}

crate::regions! {
    /// The least-squares fit's pupil mask (plan u8 arena, after the WFS masks).
    pub struct PupilMaskRegions => PupilMask<u8>, "plan.least_squares", (points: usize) {
        /// 1 for a pupil-grid point inside the pupil.
        pupil_mask = points,
    }
}

/// Entry offsets of the interpolation tables, one per unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AxisTables {
    /// Interpolation-table entries in all (one index and two weights each).
    pub entries: u32,
    /// Per WFS g: its (g, l) tables for every layer, then its (g, m) tables for every DM,
    /// each an x axis then a y axis of `nodes` entries.
    pub wfs: [u32; MAX_WFS],
    /// Per DM m: its fitting tables (m, l) for the layers of `Config::fit_layers(m)` in
    /// order, each two axes of `actuators` entries.
    pub fitting: [u32; MAX_DMS],
    /// The least-squares fit: per optimisation direction t, its (t, l) tables for every layer
    /// then its (t, m) tables for every DM, each two axes of pupil-grid points.
    pub directions: u32,
}

impl AxisTables {
    /// Entry offset of the x axis of (WFS g, layer l); the y axis follows at + nodes.
    pub const fn wfs_layer(&self, cfg: &Config, g: usize, l: usize) -> usize {
        self.wfs[g] as usize + l * 2 * cfg.wfs[g].nodes()
    }

    /// Entry offset of the x axis of (WFS g, DM m) (pseudo-open-loop propagation).
    pub const fn wfs_dm(&self, cfg: &Config, g: usize, m: usize) -> usize {
        self.wfs[g] as usize + (cfg.layers.len() + m) * 2 * cfg.wfs[g].nodes()
    }

    /// Entry offset of the x axis of the fitting table (DM m, layer l), l in `fit_layers(m)`.
    pub const fn fitting(&self, cfg: &Config, m: usize, l: usize) -> usize {
        self.fitting[m] as usize + (l - cfg.fit_layers(m).start) * 2 * cfg.dms[m].actuators as usize
    }

    /// Entry offset of the x axis of (direction t, layer l) on the pupil grid.
    pub const fn direction_layer(&self, cfg: &Config, t: usize, l: usize) -> usize {
        let per_direction = cfg.layers.len() + cfg.dms.len();
        self.directions as usize + (t * per_direction + l) * 2 * cfg.fit_grid_side()
    }

    /// Entry offset of the x axis of (direction t, DM m) on the pupil grid.
    pub const fn direction_dm(&self, cfg: &Config, t: usize, m: usize) -> usize {
        let per_direction = cfg.layers.len() + cfg.dms.len();
        self.directions as usize + (t * per_direction + cfg.layers.len() + m) * 2 * cfg.fit_grid_side()
    }

    /// The tables' entry offsets, or `None` when the entries would exceed 2^32.
    const fn new(cfg: &Config) -> Option<AxisTables> {
        let mut entries = Cursor::at(0);
        let mut wfs = [0; MAX_WFS];
        let mut g = 0;
        while g < cfg.wfs.len() {
            let pairs = cfg.layers.len() + cfg.dms.len();
            wfs[g] = entries.take(pairs * 2 * cfg.wfs[g].nodes()).offset;
            g += 1;
        }
        let mut fitting = [0; MAX_DMS];
        let mut m = 0;
        while m < cfg.dms.len() {
            let fit = cfg.fit_layers(m);
            let layers = min(fit.end, cfg.layers.len()) - min(fit.start, cfg.layers.len());
            fitting[m] = entries.take(layers * 2 * cfg.dms[m].actuators as usize).offset;
            m += 1;
        }
        let per_direction = cfg.layers.len() + cfg.dms.len();
        let directions = entries.take(cfg.fit_directions().len() * per_direction * 2 * cfg.fit_grid_side()).offset;
        match entries.len() {
            Some(total) => Some(AxisTables { entries: total, wfs, fitting, directions }),
            None => None,
        }
    }
}

/// The regions of the three plan arenas.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlanLayout {
    /// Entry offsets of the interpolation tables.
    pub axes: AxisTables,
    /// f32 arena: the interpolation weights (first).
    pub weights: WeightRegions,
    /// f32 arena: per WFS, its tables.
    pub wfs_tables: [WfsTableRegions; MAX_WFS],
    /// f32 arena: the per-coefficient tables (last).
    pub coefficient_tables: CoefficientTableRegions,
    /// u32 arena: the interpolation indices.
    pub indices: IndexRegions,
    /// u8 arena: per WFS, its masks.
    pub wfs_masks: [WfsMaskRegions; MAX_WFS],
    /// u8 arena: the least-squares pupil mask.
    pub pupil: PupilMaskRegions,
    /// Length of the plan f32 arena.
    pub f32_len: u32,
    /// Length of the plan u32 arena.
    pub u32_len: u32,
    /// Length of the plan u8 arena.
    pub u8_len: u32,
}

impl PlanLayout {
    /// The plan arenas of a configuration whose counts are within the core's capacities.
    pub(crate) const fn new(cfg: &Config) -> Result<PlanLayout, Error> {
        let Some(axes) = AxisTables::new(cfg) else {
            return Err(super::too_large("plan.u32"));
        };
        let entry_count = axes.entries as usize;

        let mut f = Cursor::at(0);
        let mut u = Cursor::at(0);
        let mut b = Cursor::at(0);
        let weights = WeightRegions::take(&mut f, entry_count);
        let indices = IndexRegions::take(&mut u, entry_count);
        let mut wfs_tables = [WfsTableRegions::EMPTY; MAX_WFS];
        let mut wfs_masks = [WfsMaskRegions::EMPTY; MAX_WFS];
        let mut g = 0;
        while g < cfg.wfs.len() {
            let wfs = &cfg.wfs[g];
            let ns = wfs.subapertures as usize;
            let nf = wfs.fine_cells();
            wfs_tables[g] = WfsTableRegions::take(&mut f, ns * ns, cfg.noise_blocks_of(g));
            wfs_masks[g] = WfsMaskRegions::take(&mut b, ns * ns, nf * nf);
            g += 1;
        }
        let coefficient_tables = CoefficientTableRegions::take(&mut f, cfg.coefficient_band_len());
        let points = cfg.fit_grid_side();
        let pupil = PupilMaskRegions::take(&mut b, points * points);
        let (Some(f32_len), Some(u32_len), Some(u8_len)) = (f.len(), u.len(), b.len()) else {
            return Err(super::too_large("plan"));
        };
        Ok(PlanLayout {
            axes,
            weights,
            wfs_tables,
            coefficient_tables,
            indices,
            wfs_masks,
            pupil,
            f32_len,
            u32_len,
            u8_len,
        })
    }
}
