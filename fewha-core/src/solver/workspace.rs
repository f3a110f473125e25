//! The scratch arena carved into the named, disjoint per-unit buffers of one step.

use crate::arena::Carver;
use crate::config::{MAX_DMS, MAX_FIT_DIRECTIONS, MAX_LAYERS, MAX_WFS};
use crate::layout::Layout;
use heapless::Vec;

/// Work space of one layer.
pub struct LayerWork<'a> {
    /// Accumulated adjoint propagation, then its wavelet transform (n^2).
    pub accumulator: &'a mut [f32],
    /// Wavelet scratch.
    pub wavelet: &'a mut [f32],
    /// Separable-interpolation intermediate.
    pub interp: &'a mut [f32],
}

/// Work space of one wavefront sensor.
pub struct WfsWork<'a> {
    /// Wavefront on the node grid.
    pub wavefront: &'a mut [f32],
    /// Slopes.
    pub slopes: &'a mut [f32],
    /// Gamma^T C^-1 (...) on the node grid: this WFS's output of phase 2.
    pub adjoint: &'a mut [f32],
    /// Separable-interpolation intermediate.
    pub interp: &'a mut [f32],
    /// Block partials of the tip-tilt means.
    pub partials: &'a mut [f32],
    /// Two padded rows of cell weights for Gamma^T.
    pub cells: &'a mut [f32],
}

/// Work space of one mirror.
pub struct DmWork<'a> {
    /// Fitted commands, then the new commands.
    pub fit: &'a mut [f32],
    /// Separable-interpolation intermediate.
    pub interp: &'a mut [f32],
}

/// The PCG's vectors.
pub struct PcgWork<'a> {
    /// z = J^-1 r.
    pub z: &'a mut [f32],
    /// s = M z.
    pub mz: &'a mut [f32],
    /// Search direction.
    pub p: &'a mut [f32],
    /// q = M p.
    pub q: &'a mut [f32],
    /// Dot-product block partials (two halves).
    pub partials: &'a mut [f32],
}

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
    /// Least-squares fit (empty lists and vectors unless `Mode::McaoFit`).
    pub fit: FitWork<'a>,
}

/// Least-squares fit: the buffers of one optimisation direction.
pub struct DirectionWork<'a> {
    /// `w_t mask P^L_t phi`.
    pub target: &'a mut [f32],
    /// `w_t mask P^DM_t p`.
    pub wave: &'a mut [f32],
    /// Interpolation intermediate.
    pub interp: &'a mut [f32],
}

/// Least-squares fit: per-direction and per-mirror buffers and the CG vectors.
pub struct FitWork<'a> {
    /// Per optimisation direction.
    pub directions: Vec<DirectionWork<'a>, MAX_FIT_DIRECTIONS>,
    /// Per DM: the transposed interpolation's intermediate.
    pub adjoint_interp: Vec<&'a mut [f32], MAX_DMS>,
    /// CG residual (command layout).
    pub r: &'a mut [f32],
    /// CG direction.
    pub p: &'a mut [f32],
    /// `A p`.
    pub q: &'a mut [f32],
    /// The right-hand side y.
    pub y: &'a mut [f32],
}

/// Carves a scratch arena (already checked to be `layout.scratch_len` long).
pub fn carve<'a>(
    layout: &Layout,
    n_layers: usize,
    n_wfs: usize,
    n_dms: usize,
    scratch: &'a mut [f32],
) -> (PcgWork<'a>, Workspace<'a>) {
    let mut c = Carver::new(scratch);
    // Regions are taken in the layout's (ascending) order.
    let z = c.take(layout.pcg_z);
    let mz = c.take(layout.pcg_mz);
    let p = c.take(layout.pcg_p);
    let q = c.take(layout.pcg_q);
    let grids = c.take(layout.layer_grids);
    let partials = c.take(layout.partials);
    let pcg = PcgWork { z, mz, p, q, partials };
    let mut layers = Vec::new();
    for l in 0..n_layers.min(MAX_LAYERS) {
        let _ = layers.push(LayerWork {
            accumulator: c.take(layout.layer_accumulator[l]),
            wavelet: c.take(layout.layer_wavelet[l]),
            interp: c.take(layout.layer_interp[l]),
        });
    }
    let mut wfs = Vec::new();
    for g in 0..n_wfs.min(MAX_WFS) {
        let _ = wfs.push(WfsWork {
            wavefront: c.take(layout.wfs_wavefront[g]),
            slopes: c.take(layout.wfs_slopes[g]),
            adjoint: c.take(layout.wfs_adjoint[g]),
            interp: c.take(layout.wfs_interp[g]),
            partials: c.take(layout.wfs_partials[g]),
            cells: c.take(layout.wfs_cells[g]),
        });
    }
    let mut dms = Vec::new();
    for m in 0..n_dms.min(MAX_DMS) {
        let _ = dms.push(DmWork { fit: c.take(layout.dm_fit[m]), interp: c.take(layout.dm_interp[m]) });
    }
    let mut directions = Vec::new();
    for t in 0..MAX_FIT_DIRECTIONS {
        if layout.eval_target[t].len == 0 {
            break;
        }
        let _ = directions.push(DirectionWork {
            target: c.take(layout.eval_target[t]),
            wave: c.take(layout.eval_wave[t]),
            interp: c.take(layout.eval_interp[t]),
        });
    }
    let mut adjoint_interp = Vec::new();
    for m in 0..n_dms.min(MAX_DMS) {
        if !directions.is_empty() {
            let _ = adjoint_interp.push(c.take(layout.dm_adjoint_interp[m]));
        }
    }
    let fit = FitWork {
        directions,
        adjoint_interp,
        r: c.take(layout.fit_r),
        p: c.take(layout.fit_p),
        q: c.take(layout.fit_q),
        y: c.take(layout.fit_y),
    };
    (pcg, Workspace { grids, layers, wfs, dms, fit })
}
