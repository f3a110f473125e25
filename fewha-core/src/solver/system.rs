//! The system operator M and the right-hand side b, applied in the three phases of
//! docs/design.md §3.7 through an [`Executor`]:
//!
//! 1. per layer: `phi_l = W^T c_l`;
//! 2. per WFS: `psi_g = Gamma_g^T C_g^-1 Gamma_g (sum_l P_{g,l} phi_l)` (layers in order), or,
//!    for b, `psi_g = Gamma_g^T C_g^-1 s_g` with the pseudo-open-loop slopes
//!    `s_g = Gamma_g sum_m P^DM_{g,m} a_m + s_meas` in closed loop;
//! 3. per layer: `y_l = W (sum_g P_{g,l}^T psi_g) + alpha D_l c_l` (sensors in order).
//!
//! Fitting (docs/design.md §3.8) is one more per-mirror phase after phase 1. Each phase's jobs write
//! only their own unit's buffers.

use super::piston::{layer_region, remove_mean};
use super::row_blocks::{self, row_blocks, splits_wavelet, MAX_ROW_BLOCKS};
use super::vector::{Iterate, UpdateJob};
use super::workspace::{DmWork, LayerWork, WfsWork, Workspace};
use crate::config::{MAX_DMS, MAX_LAYERS, MAX_WFS};
use crate::executor::{Executor, Job, Phase};
use crate::reduce::{block_count, dot_partials, Region, BLOCK};
use crate::tables::{BlockConstants, Operators};
use crate::wavelet;
use heapless::Vec;

/// What phase 2 reads for each sensor.
#[derive(Clone, Copy, Debug)]
pub enum SensorInput<'b> {
    /// The data term: the layer grids, all layers or only one (probing).
    Layers {
        /// The layer grids phi.
        grids: &'b [f32],
        /// Propagate only this layer.
        only: Option<usize>,
    },
    /// The right-hand side: the measured slope vector and, in closed loop, a^(-1).
    Measurements {
        /// The whole slope vector.
        slopes: &'b [f32],
        /// The mirror commands the slopes were measured through (closed loop).
        commands: Option<&'b [f32]>,
    },
}

struct InverseJob<'p, 'b> {
    plan: &'b Operators<'p>,
    l: usize,
    x: LayerInput<'b>,
    grid: &'b mut [f32],
    /// The level block: the layer's accumulator, unused until phase 3.
    block: &'b mut [f32],
    /// The row passes' padded rows.
    rows: &'b mut [f32],
    /// The finest level this job transforms: 1 when row blocks do level 0 after it.
    last: u32,
}

/// What phase 1 transforms for one layer.
enum LayerInput<'b> {
    /// The layer's coefficients as they are.
    Ready(&'b [f32]),
    /// The PCG's update of the previous iteration for this layer's slice of the vectors first
    /// (docs/design.md §3.7: the element-wise update and `z = J^-1 r`, then, with
    /// `remove_piston`, the layer's piston off z), then z is transformed while in cache.
    Updated { update: UpdateJob<'b>, remove_piston: bool },
}

impl Job for InverseJob<'_, '_> {
    fn run(&mut self) {
        let cfg = self.plan.config();
        let n = cfg.layers[self.l].size as usize;
        let x: &[f32] = match &mut self.x {
            LayerInput::Ready(x) => x,
            LayerInput::Updated { update, remove_piston, .. } => {
                update.run();
                let z = update.z();
                if *remove_piston {
                    let region = layer_region(cfg, self.l);
                    remove_mean(z, Region { base: 0, ..region });
                }
                z
            }
        };
        let (w, levels) = (cfg.basis.wavelet, cfg.levels_of(self.l));
        if self.last == 0 {
            // The whole transform, straight from the coefficients.
            wavelet::inverse_2d_into_split(w, levels, n, x, self.grid, self.block, self.rows);
        } else {
            // The finest level follows in row blocks, which read the grid in place.
            self.grid.copy_from_slice(x);
            wavelet::inverse_levels_split(w, levels, self.last, n, self.grid, self.block, self.rows);
        }
    }
}

struct SensorJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    g: usize,
    input: SensorInput<'b>,
    work: &'b mut WfsWork<'w>,
    /// The wavefront was formed by row blocks in a phase before (see [`sensors`]).
    propagated: bool,
}

/// Phase 2's first half when the sensors are split: one block of a sensor's node rows of
/// `sum_l P_{g,l} phi_l`.
struct WavefrontRowsJob<'p, 'b> {
    plan: &'b Operators<'p>,
    g: usize,
    grids: &'b [f32],
    only: Option<usize>,
    rows: core::ops::Range<usize>,
    wavefront: &'b mut [f32],
}

impl Job for WavefrontRowsJob<'_, '_> {
    fn run(&mut self) {
        let (plan, g, only) = (self.plan, self.g, self.only);
        propagate_rows(plan, g, self.grids, only, self.wavefront, self.rows.clone());
    }
}

/// The layers phase 2 propagates for `only`.
fn sensor_layers(plan: &Operators, only: Option<usize>) -> core::ops::Range<usize> {
    match only {
        Some(l) => l..l + 1,
        None => 0..plan.config().layers.len(),
    }
}

/// `wavefront = sum_l P_{g,l} phi_l` (layers in order) over the node rows `rows`:
/// `wavefront` holds those rows.
fn propagate_rows(
    plan: &Operators,
    g: usize,
    grids: &[f32],
    only: Option<usize>,
    wavefront: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    let cfg = plan.config();
    for (i, l) in sensor_layers(plan, only).enumerate() {
        let offset = cfg.coefficient_offset(l);
        let grid = &grids[offset..offset + cfg.layers[l].len()];
        plan.propagation(g, l).apply_rows(grid, wavefront, i > 0, rows.clone());
    }
}

impl Job for SensorJob<'_, '_, '_> {
    fn run(&mut self) {
        let plan = self.plan;
        let cfg = plan.config();
        let g = self.g;
        let w = &mut *self.work;
        let sh = plan.shack_hartmann(g);
        match self.input {
            SensorInput::Layers { grids, only } => {
                if !self.propagated {
                    let nodes = cfg.wfs[g].nodes();
                    propagate_rows(plan, g, grids, only, w.adjoint, 0..nodes);
                }
                sh.apply(w.adjoint, w.slopes);
            }
            SensorInput::Measurements { slopes, commands } => {
                let offset = cfg.slope_offset(g);
                let measured = &slopes[offset..offset + cfg.wfs[g].slope_len()];
                match commands {
                    Some(commands) => {
                        for (m, dm) in cfg.dms.iter().enumerate() {
                            let offset = cfg.command_offset(m);
                            let a = &commands[offset..offset + dm.len()];
                            plan.mirror_propagation(g, m).apply(a, w.adjoint, m > 0);
                        }
                        sh.apply(w.adjoint, w.slopes);
                        for (s, m) in w.slopes.iter_mut().zip(measured) {
                            *s += *m;
                        }
                    }
                    None => w.slopes.copy_from_slice(measured),
                }
            }
        }
        plan.noise(g).apply(w.slopes, w.partials);
        // Over the wavefront, which Gamma has consumed.
        sh.apply_adjoint(w.slopes, w.adjoint, w.cells);
    }
}

struct LayerJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    l: usize,
    sensors: &'b [WfsWork<'w>],
    work: &'b mut LayerWork<'w>,
    /// The layer's grid, read by phase 2 and free now: `W`'s level block.
    grid: &'b mut [f32],
    x: Option<&'b [f32]>,
    out: &'b mut [f32],
    dots: Option<LayerDots<'b>>,
}

/// The PCG's two dot products over one layer, formed by its layer job while `out` and `x` are
/// still in cache: the block partials of `(r, x)` and `(out, x)` over the layer's own blocks
/// (docs/design.md §3.9: the same blocks and trees as a separate pass, so the same bits).
struct LayerDots<'b> {
    r: &'b [f32],
    rho: &'b mut [f32],
    mu: &'b mut [f32],
}

impl Job for LayerJob<'_, '_, '_> {
    fn run(&mut self) {
        let n = self.plan.config().layers[self.l].size as usize;
        let w = &mut *self.work;
        accumulate_adjoint(self.plan, self.l, self.sensors, w.interp, w.accumulator, 0..n);
        finish_layer(self.plan, self.l, w, self.grid, self.x, self.out, self.dots.as_mut(), 0);
    }
}

/// `acc = sum_g P_{g,l}^T psi_g` (sensors in order) over the layer rows `rows`: `acc` and
/// `interp` hold those rows only.
fn accumulate_adjoint(
    plan: &Operators,
    l: usize,
    sensors: &[WfsWork],
    interp: &mut [f32],
    acc: &mut [f32],
    rows: core::ops::Range<usize>,
) {
    acc.fill(0.0);
    for (g, sensor) in sensors.iter().enumerate() {
        plan.propagation(g, l).apply_adjoint_rows(sensor.adjoint, interp, acc, rows.clone());
    }
}

/// The rest of a layer job once its accumulator holds `sum_g P^T psi_g`: `W` from level
/// `first` (1 when row blocks did level 0) with the layer's `grid` as its level block, then
/// `out = acc + alpha D x` (or `acc`), then the dot partials.
#[allow(clippy::too_many_arguments)]
fn finish_layer(
    plan: &Operators,
    l: usize,
    w: &mut LayerWork,
    grid: &mut [f32],
    x: Option<&[f32]>,
    out: &mut [f32],
    dots: Option<&mut LayerDots>,
    first: u32,
) {
    let cfg = plan.config();
    let n = cfg.layers[l].size as usize;
    let (wavelet, levels) = (cfg.basis.wavelet, cfg.levels_of(l));
    wavelet::forward_levels_split(wavelet, levels, first, n, w.accumulator, grid, w.wavelet_rows);
    match x {
        Some(x) => {
            // alpha D row by row, from its band's row.
            let offset = cfg.coefficient_offset(l);
            let len = (n * n).min(out.len()).min(w.accumulator.len()).min(x.len());
            let (out, acc, x) = (&mut out[..len], &w.accumulator[..len], &x[..len]);
            plan.prior().for_each_row(offset..offset + len, |run, prior| {
                let row = out[run.clone()].iter_mut().zip(&acc[run.clone()]).zip(prior.iter().zip(&x[run]));
                for ((o, a), (d, x)) in row {
                    *o = *a + *d * *x;
                }
            });
        }
        None => out.copy_from_slice(w.accumulator),
    }
    if let (Some(dots), Some(x)) = (dots, x) {
        dot_partials(dots.r, x, dots.rho);
        dot_partials(out, x, dots.mu);
    }
}

/// Phase 3's first half when the layers are split (see [`layers`]): one block of a layer's
/// rows of `sum_g P^T psi_g`.
struct AdjointRowsJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    l: usize,
    sensors: &'b [WfsWork<'w>],
    rows: core::ops::Range<usize>,
    interp: &'b mut [f32],
    acc: &'b mut [f32],
}

impl Job for AdjointRowsJob<'_, '_, '_> {
    fn run(&mut self) {
        accumulate_adjoint(self.plan, self.l, self.sensors, self.interp, self.acc, self.rows.clone());
    }
}

/// Phase 3's second half when the layers are split: [`finish_layer`].
struct FinishJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    l: usize,
    work: &'b mut LayerWork<'w>,
    /// The layer's grid, free in phase 3: `W`'s level block.
    grid: &'b mut [f32],
    x: Option<&'b [f32]>,
    out: &'b mut [f32],
    dots: Option<LayerDots<'b>>,
    first: u32,
}

impl Job for FinishJob<'_, '_, '_> {
    fn run(&mut self) {
        finish_layer(self.plan, self.l, self.work, self.grid, self.x, self.out, self.dots.as_mut(), self.first);
    }
}

struct FittingJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    m: usize,
    grids: &'b [f32],
    work: &'b mut DmWork<'w>,
}

impl Job for FittingJob<'_, '_, '_> {
    fn run(&mut self) {
        let plan = self.plan;
        let cfg = plan.config();
        let w = &mut *self.work;
        for (i, l) in cfg.fit_layers(self.m).enumerate() {
            let offset = cfg.coefficient_offset(l);
            let grid = &self.grids[offset..offset + cfg.layers[l].len()];
            plan.fitting(self.m, l).apply(grid, w.fitted, i > 0);
        }
    }
}

/// Splits a coefficient-shaped vector into per-layer slices (at most `MAX_LAYERS`, which the
/// layout guarantees).
fn per_layer<'b>(plan: &Operators, mut v: &'b mut [f32]) -> Vec<&'b mut [f32], MAX_LAYERS> {
    let mut out = Vec::new();
    for layer in plan.config().layers.iter().take(MAX_LAYERS) {
        let rest = core::mem::take(&mut v);
        let len = layer.len().min(rest.len());
        let (head, tail) = rest.split_at_mut(len);
        if out.push(head).is_err() {
            break;
        }
        v = tail;
    }
    out
}

fn wanted(only: Option<usize>, l: usize) -> bool {
    only.is_none_or(|o| o == l)
}

/// Phase 1: `grids_l = W^T x_l` (for every layer, or only one).
pub fn inverse_transform<E: Executor>(plan: &Operators, exec: &E, x: &[f32], ws: &mut Workspace, only: Option<usize>) {
    let cfg = plan.config();
    let (blocks, split) = inverse_split(plan, exec, ws, only);
    let mut jobs: Phase<InverseJob, MAX_LAYERS> = Phase::new();
    let grids = per_layer(plan, &mut *ws.grids);
    for ((l, grid), work) in grids.into_iter().enumerate().zip(ws.layers.iter_mut()) {
        if wanted(only, l) {
            let offset = cfg.coefficient_offset(l);
            let x = &x[offset..offset + cfg.layers[l].len()];
            let last = u32::from(split[l]);
            let (block, rows) = (&mut *work.accumulator, &mut *work.wavelet_rows);
            jobs.push(InverseJob { plan, l, x: LayerInput::Ready(x), grid, block, rows, last });
        }
    }
    jobs.run(exec);
    inverse_finest(plan, exec, ws, &split, blocks);
}

/// The row blocks of phase 1 for this executor: how many, and which layers' finest level.
fn inverse_split<E: Executor>(
    plan: &Operators,
    exec: &E,
    ws: &Workspace,
    only: Option<usize>,
) -> (usize, [bool; MAX_LAYERS]) {
    let blocks = row_blocks(exec.threads(), plan.config().layers.len());
    (blocks, wavelet_split(plan, ws, only, blocks))
}

/// Which layers (those `only` names) run their transform's finest level in `blocks` row
/// blocks ([`splits_wavelet`]).
fn wavelet_split(plan: &Operators, ws: &Workspace, only: Option<usize>, blocks: usize) -> [bool; MAX_LAYERS] {
    let mut split = [false; MAX_LAYERS];
    for ((l, work), split) in ws.layers.iter().enumerate().zip(split.iter_mut()) {
        *split = wanted(only, l) && splits_wavelet(plan, l, work, blocks);
    }
    split
}

/// Phase 1's finest level in row blocks for the layers in `split` (none: nothing to do).
fn inverse_finest<E: Executor>(
    plan: &Operators,
    exec: &E,
    ws: &mut Workspace,
    split: &[bool; MAX_LAYERS],
    blocks: usize,
) {
    if split.iter().any(|&s| s) {
        let mut grids = per_layer(plan, &mut *ws.grids);
        row_blocks::inverse_finest(plan, exec, &mut ws.layers, &mut grids, split, blocks);
    }
}

/// The PCG's update of the previous iteration, applied to the vectors `pending` names (see
/// [`Pending`]), fused with phase 1 on its result: per layer, the update of the layer's slice,
/// its piston off z (with `remove_piston`), then `grids_l = W^T z_l` while z_l is in cache.
/// The same element-wise arithmetic as the separate update pass and piston removal, one
/// phase fewer.
pub fn update_and_inverse_transform<E: Executor>(plan: &Operators, exec: &E, pending: Pending, ws: &mut Workspace) {
    let cfg = plan.config();
    let Pending { z, mz, iterate, step, inverse, remove_piston } = pending;
    let (blocks, split) = inverse_split(plan, exec, ws, None);
    let mut jobs: Phase<InverseJob, MAX_LAYERS> = Phase::new();
    let grids = per_layer(plan, &mut *ws.grids);
    let Iterate { p, q, c, r } = iterate;
    let slices = per_layer(plan, z).into_iter().zip(per_layer(plan, p)).zip(per_layer(plan, q));
    let slices = slices.zip(per_layer(plan, c).into_iter().zip(per_layer(plan, r)));
    for (((l, grid), work), (((z, p), q), (c, r))) in
        grids.into_iter().enumerate().zip(ws.layers.iter_mut()).zip(slices)
    {
        let (offset, len) = (cfg.coefficient_offset(l), cfg.layers[l].len());
        let mz = &mz[offset..offset + len];
        let update = UpdateJob::new(z, mz, Iterate { p, q, c, r }, step, Some((inverse, offset)));
        let x = LayerInput::Updated { update, remove_piston };
        let (block, rows) = (&mut *work.accumulator, &mut *work.wavelet_rows);
        jobs.push(InverseJob { plan, l, x, grid, block, rows, last: u32::from(split[l]) });
    }
    jobs.run(exec);
    inverse_finest(plan, exec, ws, &split, blocks);
}

/// An update of Algorithm 2 not yet applied (see [`update_and_inverse_transform`]).
pub struct Pending<'b> {
    /// The preconditioned residual, replaced by the next one.
    pub z: &'b mut [f32],
    /// `M z` of the iteration that computed the step.
    pub mz: &'b [f32],
    /// p, q, c and r.
    pub iterate: Iterate<'b>,
    /// `(alpha, beta, first iteration)`.
    pub step: (f32, f32, bool),
    /// The inverse preconditioner `J^-1`.
    pub inverse: BlockConstants<'b>,
    /// Remove each layer's piston from the new z.
    pub remove_piston: bool,
}

/// Phase 2 for every sensor.
///
/// When the executor has more threads than there are sensors and the input is the layer
/// grids, the phase runs as two: the propagated wavefront per block of each sensor's node
/// rows ([`row_blocks`]), then the rest per sensor; the same kernels on the same elements,
/// so the same bits.
pub fn sensors<E: Executor>(plan: &Operators, exec: &E, input: SensorInput, wfs: &mut [WfsWork]) {
    let blocks = row_blocks(exec.threads(), wfs.len());
    let split = match (blocks > 1, input) {
        (true, SensorInput::Layers { grids, only }) => wavefronts(plan, exec, grids, only, blocks, wfs),
        _ => [false; MAX_WFS],
    };
    let mut jobs: Phase<SensorJob, MAX_WFS> = Phase::new();
    for ((g, work), propagated) in wfs.iter_mut().enumerate().zip(split) {
        jobs.push(SensorJob { plan, g, input, work, propagated });
    }
    jobs.run(exec);
}

/// The first half of a split phase 2: every sensor's wavefront by row blocks; which
/// sensors were split. Not inlined: its phase of up to `MAX_WFS * MAX_ROW_BLOCKS` jobs is on
/// the stack only when it runs (never on a one-thread executor, such as a firmware's).
#[inline(never)]
fn wavefronts<E: Executor>(
    plan: &Operators,
    exec: &E,
    grids: &[f32],
    only: Option<usize>,
    blocks: usize,
    wfs: &mut [WfsWork],
) -> [bool; MAX_WFS] {
    let mut split = [false; MAX_WFS];
    let mut jobs: Phase<WavefrontRowsJob, { MAX_WFS * MAX_ROW_BLOCKS }> = Phase::new();
    for ((g, work), split) in wfs.iter_mut().enumerate().zip(split.iter_mut()) {
        *split = wavefront_rows(plan, g, grids, only, blocks, work, &mut jobs);
    }
    jobs.run(exec);
    split
}

/// Pushes the row-block jobs of sensor `g`'s wavefront, each with its own rows of it;
/// false (nothing pushed) when the wavefront buffer is too short.
fn wavefront_rows<'p, 'b>(
    plan: &'b Operators<'p>,
    g: usize,
    grids: &'b [f32],
    only: Option<usize>,
    blocks: usize,
    work: &'b mut WfsWork,
    jobs: &mut Phase<WavefrontRowsJob<'p, 'b>, { MAX_WFS * MAX_ROW_BLOCKS }>,
) -> bool {
    let nodes = plan.config().wfs[g].nodes();
    if nodes * nodes > work.adjoint.len() {
        return false;
    }
    let mut wavefront = &mut work.adjoint[..nodes * nodes];
    for rows in row_blocks::ranges(nodes, blocks) {
        let (w, rest) = core::mem::take(&mut wavefront).split_at_mut(rows.len() * nodes);
        wavefront = rest;
        jobs.push(WavefrontRowsJob { plan, g, grids, only, rows, wavefront: w });
    }
    true
}

/// Phase 3: `out_l = W sum_g P^T psi_g (+ alpha D x_l)` (every layer, or only one); with
/// `dots = (r, rho, mu)` (every layer, `x` given, [`dots_fuse`]) also the block partials `rho`
/// of `(r, x)` and `mu` of `(out, x)`, each layer job over its own blocks.
///
/// When the executor has more threads than there are layers, the phase runs as two: the
/// adjoint propagation per row block of each layer ([`row_blocks`]), then the rest per
/// layer; the same kernels on the same elements, so the same bits.
pub fn layers<E: Executor>(
    plan: &Operators,
    exec: &E,
    ws: &mut Workspace,
    x: Option<&[f32]>,
    out: &mut [f32],
    only: Option<usize>,
    dots: Option<(&[f32], &mut [f32], &mut [f32])>,
) {
    let cfg = plan.config();
    let blocks = row_blocks(exec.threads(), cfg.layers.len());
    let mut split = [false; MAX_LAYERS];
    if blocks > 1 {
        adjoint_rows(plan, exec, ws, only, blocks);
        split = wavelet_split(plan, ws, only, blocks);
        let mut grids = per_layer(plan, &mut *ws.grids);
        row_blocks::forward_finest(plan, exec, &mut ws.layers, &mut grids, &split, blocks);
    }
    let outs = per_layer(plan, out).into_iter().zip(per_layer(plan, &mut *ws.grids));
    let sensors = &ws.wfs[..];
    let (r, mut rho, mut mu) = match dots {
        Some((r, rho, mu)) => (Some(r), rho, mu),
        None => (None, &mut [][..], &mut [][..]),
    };
    let mut fused: Phase<LayerJob, MAX_LAYERS> = Phase::new();
    let mut finish: Phase<FinishJob, MAX_LAYERS> = Phase::new();
    for ((l, (out, grid)), work) in outs.enumerate().zip(ws.layers.iter_mut()) {
        let len = cfg.layers[l].len();
        let offset = cfg.coefficient_offset(l);
        // This layer's blocks of the partials (the layers are whole blocks, `dots_fuse`).
        let count = block_count(len).min(rho.len()).min(mu.len());
        let (layer_rho, rest_rho) = core::mem::take(&mut rho).split_at_mut(count);
        let (layer_mu, rest_mu) = core::mem::take(&mut mu).split_at_mut(count);
        (rho, mu) = (rest_rho, rest_mu);
        if wanted(only, l) {
            let x = x.map(|x| &x[offset..offset + len]);
            let dots = r.map(|r| LayerDots { r: &r[offset..offset + len], rho: layer_rho, mu: layer_mu });
            if blocks > 1 {
                finish.push(FinishJob { plan, l, work, grid, x, out, dots, first: u32::from(split[l]) });
            } else {
                fused.push(LayerJob { plan, l, sensors, work, grid, x, out, dots });
            }
        }
    }
    if blocks > 1 {
        finish.run(exec);
    } else {
        fused.run(exec);
    }
}

/// The first half of a split phase 3: `accumulator_l = sum_g P_{g,l}^T psi_g` by row blocks
/// of `ceil(n / blocks)` rows, each block with its own rows of the layer's accumulator and
/// of its interpolation scratch. Not inlined, for the same reason as [`wavefronts`].
#[inline(never)]
fn adjoint_rows<E: Executor>(plan: &Operators, exec: &E, ws: &mut Workspace, only: Option<usize>, blocks: usize) {
    let cfg = plan.config();
    let mut jobs: Phase<AdjointRowsJob, { MAX_LAYERS * MAX_ROW_BLOCKS }> = Phase::new();
    let sensors = &ws.wfs[..];
    for (l, work) in ws.layers.iter_mut().enumerate() {
        if !wanted(only, l) {
            continue;
        }
        let n = cfg.layers[l].size as usize;
        let nodes = work.interp.len() / n.max(1);
        let accs = row_blocks::parts(work.accumulator, n, blocks, n);
        let interps = row_blocks::parts(work.interp, n, blocks, nodes);
        for ((rows, acc), interp) in row_blocks::ranges(n, blocks).zip(accs).zip(interps) {
            jobs.push(AdjointRowsJob { plan, l, sensors, rows, interp, acc });
        }
    }
    jobs.run(exec);
}

/// Whether [`system_after_inverse`] can form the dot products in the layer jobs: every
/// layer is a whole number of reduction blocks, so no block straddles two layers.
pub fn dots_fuse(plan: &Operators) -> bool {
    plan.config().layers.iter().all(|layer| layer.len() % BLOCK == 0)
}

/// `out = M x`.
pub fn apply_system<E: Executor>(plan: &Operators, exec: &E, x: &[f32], out: &mut [f32], ws: &mut Workspace) {
    inverse_transform(plan, exec, x, ws, None);
    system_after_inverse(plan, exec, x, out, ws, None);
}

/// Phases 2 and 3 of `out = M x` on the layer grids phase 1 left in `ws.grids`; with
/// `dots = (r, rho, mu)` (only when [`dots_fuse`] holds) the layer jobs also form the block
/// partials `rho` of `(r, x)` and `mu` of `(out, x)` (one phase and one pass over three
/// vectors fewer than a separate dot pass).
pub fn system_after_inverse<E: Executor>(
    plan: &Operators,
    exec: &E,
    x: &[f32],
    out: &mut [f32],
    ws: &mut Workspace,
    dots: Option<(&[f32], &mut [f32], &mut [f32])>,
) {
    sensors(plan, exec, SensorInput::Layers { grids: ws.grids, only: None }, &mut ws.wfs);
    layers(plan, exec, ws, Some(x), out, None, dots);
}

/// `out = b = W A^T C^-1 s` with `s` the (pseudo-open-loop when `commands` is given) slopes.
pub fn right_hand_side<E: Executor>(
    plan: &Operators,
    exec: &E,
    slopes: &[f32],
    commands: Option<&[f32]>,
    out: &mut [f32],
    ws: &mut Workspace,
) {
    sensors(plan, exec, SensorInput::Measurements { slopes, commands }, &mut ws.wfs);
    layers(plan, exec, ws, None, out, None, None);
}

/// DM fitting: `ws.dms[m].fitted = F_m W^T c` for every mirror.
pub fn fitting<E: Executor>(plan: &Operators, exec: &E, c: &[f32], ws: &mut Workspace) {
    inverse_transform(plan, exec, c, ws, None);
    let mut jobs: Phase<FittingJob, MAX_DMS> = Phase::new();
    let grids = &*ws.grids;
    for (m, work) in ws.dms.iter_mut().enumerate() {
        jobs.push(FittingJob { plan, m, grids, work });
    }
    jobs.run(exec);
}
