//! The scratch arena carved into the named, disjoint per-unit buffers of one step (the views
//! generated from the region declarations of [`crate::layout::scratch`]).

use crate::arena::Carver;
use crate::config::{Config, MAX_DMS, MAX_FIT_DIRECTIONS, MAX_LAYERS, MAX_WFS};
use crate::layout::Layout;
use heapless::Vec;

pub use crate::layout::scratch::{DirectionWork, DmWork, LayerWork, LeastSquaresWork, PcgWork, WfsWork};

/// Everything the operator phases need besides their input and output vectors.
pub struct Workspace<'a> {
    /// Layer grids phi (concatenated like the coefficients).
    pub grids: &'a mut [f32],
    /// Per layer.
    pub layers: Vec<LayerWork<'a>, MAX_LAYERS>,
    /// Per WFS.
    pub wfs: Vec<WfsWork<'a>, MAX_WFS>,
    /// Per DM.
    pub dms: Vec<DmWork<'a>, MAX_DMS>,
    /// Least-squares fit: per optimisation direction (empty unless `Mode::McaoFit`).
    pub directions: Vec<DirectionWork<'a>, MAX_FIT_DIRECTIONS>,
    /// Least-squares fit: the CG vectors (empty unless `Mode::McaoFit`).
    pub least_squares: LeastSquaresWork<'a>,
}

/// At most `N` items (`take(N)`, so no push can fail).
fn bounded<T, const N: usize>(items: impl Iterator<Item = T>) -> Vec<T, N> {
    let mut out = Vec::new();
    for item in items.take(N) {
        if out.push(item).is_err() {
            break;
        }
    }
    out
}

/// Carves a scratch arena (already checked to be `layout.scratch_len()` long) into the
/// PCG's vectors and the operators' workspace, in the layout's (ascending) order.
pub fn carve<'a>(cfg: &Config, layout: &Layout, scratch: &'a mut [f32]) -> (PcgWork<'a>, Workspace<'a>) {
    let w = &layout.scratch;
    let mut c = Carver::new(scratch);
    let pcg = w.pcg.carve(&mut c);
    let grids = w.grids.carve(&mut c).layer_grids;
    let layers = bounded(w.layers.iter().take(cfg.layers.len()).map(|r| r.carve(&mut c)));
    let wfs = bounded(w.wfs.iter().take(cfg.wfs.len()).map(|r| r.carve(&mut c)));
    let dms = bounded(w.dms.iter().take(cfg.dms.len()).map(|r| r.carve(&mut c)));
    let directions = bounded(w.directions.iter().take(cfg.fit_directions().len()).map(|r| r.carve(&mut c)));
    let least_squares = w.least_squares.carve(&mut c);
    (pcg, Workspace { grids, layers, wfs, dms, directions, least_squares })
}
