//! The scratch arena: the buffers of one step, per unit. Every step writes each element
//! before it reads it, so the contents on entry never matter.

use super::{max, Cursor, Error};
use crate::config::{Config, MAX_DMS, MAX_FIT_DIRECTIONS, MAX_LAYERS, MAX_WFS};
use crate::operators::shack_hartmann::ShackHartmann;
use crate::reduce::block_count;
use crate::wavelet;

crate::regions! {
    /// The PCG's vectors.
    pub struct PcgRegions => PcgWork<f32>, "scratch.pcg", (coefficients: usize) {
        /// z = J^-1 r (also the new right-hand side during the update).
        z = coefficients,
        /// s = M z.
        mz = coefficients,
        /// Search direction p.
        p = coefficients,
        /// q = M p.
        q = coefficients,
        /// Block partial sums of the two fused dot products (two halves).
        dot_partials = 2 * block_count(coefficients),
    }
}

crate::regions! {
    /// The layer grids, shared by the phases of one operator application.
    pub struct GridRegions => GridWork<f32>, "scratch", (coefficients: usize) {
        /// Layer grids phi = W^T c (concatenated like the coefficients).
        layer_grids = coefficients,
    }
}

crate::regions! {
    /// Work space of one layer.
    pub struct LayerRegions => LayerWork<f32>, "scratch.layer", (n: usize, max_nodes: usize) {
        /// Accumulated adjoint propagation, then its wavelet transform (n^2); in phase 1 the
        /// level block of `W^T` (phase 3's `W` uses the layer's grid, free by then).
        accumulator = n * n,
        /// The wavelet row passes' padded polyphase rows.
        wavelet_rows = wavelet::row_scratch_len(n),
        /// Intermediate of the separable transposed interpolation.
        interp = n * max_nodes,
    }
}

crate::regions! {
    /// Work space of one wavefront sensor.
    pub struct WfsRegions => WfsWork<f32>, "scratch.wfs", (nodes: usize, subapertures: usize, fine_cells: usize) {
        /// Slopes (x then y).
        slopes = 2 * subapertures,
        /// The node grid of phase 2: first the propagated wavefront `sum_l P phi_l`, which
        /// Gamma reads into the slopes, then `Gamma^T C^-1 (...)`, which Gamma^T assigns over
        /// it: this WFS's output of phase 2, read by the layer phase.
        adjoint = nodes * nodes,
        /// Block partials of the tip-tilt means.
        partials = 2 * block_count(subapertures),
        /// Two padded rows of cell weights for Gamma^T.
        cells = ShackHartmann::adjoint_scratch_len(fine_cells),
    }
}

crate::regions! {
    /// Work space of one mirror.
    pub struct DmRegions => DmWork<f32>, "scratch.dm", (actuators: usize, points: usize) {
        /// The fitted commands a~ (DM fitting or the least-squares fit), then the new
        /// commands.
        fitted = actuators * actuators,
        /// Least-squares fit: intermediate of the transposed interpolation from the pupil
        /// grid (empty unless `Mode::McaoFit`).
        least_squares_interp = actuators * points,
    }
}

crate::regions! {
    /// Least-squares fit: the buffers of one optimisation direction on the pupil grid.
    pub struct DirectionRegions => DirectionWork<f32>, "scratch.direction", (points: usize) {
        /// `w_t mask P^L_t phi`.
        target = points * points,
        /// `w_t mask P^DM_t p`.
        wave = points * points,
    }
}

crate::regions! {
    /// Least-squares fit: the CG's vectors (command layout; empty unless `Mode::McaoFit`).
    pub struct LeastSquaresRegions => LeastSquaresWork<f32>, "scratch.least_squares", (commands: usize) {
        /// CG residual.
        r = commands,
        /// CG direction.
        p = commands,
        /// `A p`.
        q = commands,
        /// The right-hand side y.
        y = commands,
    }
}

/// The regions of the scratch arena, unit by unit, in arena order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScratchLayout {
    /// The PCG vectors.
    pub pcg: PcgRegions,
    /// The layer grids.
    pub grids: GridRegions,
    /// Per layer.
    pub layers: [LayerRegions; MAX_LAYERS],
    /// Per WFS.
    pub wfs: [WfsRegions; MAX_WFS],
    /// Per DM.
    pub dms: [DmRegions; MAX_DMS],
    /// Least-squares fit: per optimisation direction.
    pub directions: [DirectionRegions; MAX_FIT_DIRECTIONS],
    /// Least-squares fit: the CG vectors.
    pub least_squares: LeastSquaresRegions,
    /// Length of the scratch arena.
    pub len: u32,
}

/// The largest value of `f(unit)` over `count` units.
macro_rules! largest {
    ($count:expr, |$i:ident| $value:expr) => {{
        let mut largest = 0;
        let mut $i = 0;
        while $i < $count {
            largest = max(largest, $value);
            $i += 1;
        }
        largest
    }};
}

impl ScratchLayout {
    /// The scratch arena of a configuration whose counts are within the core's capacities.
    pub(crate) const fn new(cfg: &Config) -> Result<ScratchLayout, Error> {
        let coefficients = cfg.coefficient_len();
        let max_nodes = largest!(cfg.wfs.len(), |g| cfg.wfs[g].nodes());
        let points = cfg.fit_grid_side();
        let least_squares = cfg.fit_directions().len();

        let mut w = Cursor::at(0);
        let pcg = PcgRegions::take(&mut w, coefficients);
        let grids = GridRegions::take(&mut w, coefficients);
        let mut layers = [LayerRegions::EMPTY; MAX_LAYERS];
        let mut l = 0;
        while l < cfg.layers.len() {
            layers[l] = LayerRegions::take(&mut w, cfg.layers[l].size as usize, max_nodes);
            l += 1;
        }
        let mut wfs = [WfsRegions::EMPTY; MAX_WFS];
        let mut g = 0;
        while g < cfg.wfs.len() {
            let sensor = &cfg.wfs[g];
            let ns = sensor.subapertures as usize;
            wfs[g] = WfsRegions::take(&mut w, sensor.nodes(), ns * ns, sensor.fine_cells());
            g += 1;
        }
        let mut dms = [DmRegions::EMPTY; MAX_DMS];
        let mut m = 0;
        while m < cfg.dms.len() {
            dms[m] = DmRegions::take(&mut w, cfg.dms[m].actuators as usize, points);
            m += 1;
        }
        let mut directions = [DirectionRegions::EMPTY; MAX_FIT_DIRECTIONS];
        let mut t = 0;
        while t < least_squares {
            directions[t] = DirectionRegions::take(&mut w, points);
            t += 1;
        }
        let fitted = if least_squares > 0 { cfg.command_len() } else { 0 };
        let least_squares = LeastSquaresRegions::take(&mut w, fitted);
        let Some(len) = w.len() else {
            return Err(super::too_large("scratch"));
        };
        Ok(ScratchLayout { pcg, grids, layers, wfs, dms, directions, least_squares, len })
    }
}
