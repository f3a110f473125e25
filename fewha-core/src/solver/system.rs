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

use super::vector::{Iterate, UpdateJob};
use super::workspace::{DmWork, LayerWork, WfsWork, Workspace};
use crate::config::{MAX_DMS, MAX_LAYERS, MAX_WFS};
use crate::executor::{Executor, Job, Phase};
use crate::plan::Operators;
use crate::reconstructor::piston::{layer_region, remove_mean};
use crate::reduce::{block_count, dot_partials, Region, BLOCK};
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
    scratch: &'b mut [f32],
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
        match &mut self.x {
            LayerInput::Ready(x) => self.grid.copy_from_slice(x),
            LayerInput::Updated { update, remove_piston, .. } => {
                update.run();
                let z = update.z();
                if *remove_piston {
                    let region = layer_region(cfg, self.l);
                    remove_mean(z, Region { base: 0, ..region });
                }
                self.grid.copy_from_slice(z);
            }
        }
        wavelet::inverse_2d(cfg.basis.wavelet, cfg.levels_of(self.l), n, self.grid, self.scratch);
    }
}

struct SensorJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    g: usize,
    input: SensorInput<'b>,
    work: &'b mut WfsWork<'w>,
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
                let layers = match only {
                    Some(l) => l..l + 1,
                    None => 0..cfg.layers.len(),
                };
                for (i, l) in layers.enumerate() {
                    let offset = cfg.coefficient_offset(l);
                    let grid = &grids[offset..offset + cfg.layers[l].len()];
                    plan.propagation(g, l).apply(grid, w.interp, w.wavefront, i > 0);
                }
                sh.apply(w.wavefront, w.slopes);
            }
            SensorInput::Measurements { slopes, commands } => {
                let offset = cfg.slope_offset(g);
                let measured = &slopes[offset..offset + cfg.wfs[g].slope_len()];
                match commands {
                    Some(commands) => {
                        for (m, dm) in cfg.dms.iter().enumerate() {
                            let offset = cfg.command_offset(m);
                            let a = &commands[offset..offset + dm.len()];
                            plan.mirror_propagation(g, m).apply(a, w.interp, w.wavefront, m > 0);
                        }
                        sh.apply(w.wavefront, w.slopes);
                        for (s, m) in w.slopes.iter_mut().zip(measured) {
                            *s += *m;
                        }
                    }
                    None => w.slopes.copy_from_slice(measured),
                }
            }
        }
        plan.noise(g).apply(w.slopes, w.partials);
        sh.apply_adjoint(w.slopes, w.adjoint, w.cells);
    }
}

struct LayerJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    l: usize,
    sensors: &'b [WfsWork<'w>],
    work: &'b mut LayerWork<'w>,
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
        let plan = self.plan;
        let cfg = plan.config();
        let l = self.l;
        let n = cfg.layers[l].size as usize;
        let w = &mut *self.work;
        for a in w.accumulator.iter_mut() {
            *a = 0.0;
        }
        for (g, sensor) in self.sensors.iter().enumerate() {
            plan.propagation(g, l).apply_adjoint(sensor.adjoint, w.interp, w.accumulator);
        }
        wavelet::forward_2d(cfg.basis.wavelet, cfg.levels_of(l), n, w.accumulator, w.wavelet);
        match self.x {
            Some(x) => {
                let offset = cfg.coefficient_offset(l);
                let prior = &plan.prior()[offset..offset + n * n];
                for (((o, a), d), x) in self.out.iter_mut().zip(w.accumulator.iter()).zip(prior).zip(x) {
                    *o = *a + *d * *x;
                }
            }
            None => self.out.copy_from_slice(w.accumulator),
        }
        if let (Some(dots), Some(x)) = (self.dots.as_mut(), self.x) {
            dot_partials(dots.r, x, dots.rho);
            dot_partials(self.out, x, dots.mu);
        }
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
            plan.fitting(self.m, l).apply(grid, w.interp, w.fitted, i > 0);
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
    let mut jobs: Phase<InverseJob, MAX_LAYERS> = Phase::new();
    let grids = per_layer(plan, &mut *ws.grids);
    for ((l, grid), work) in grids.into_iter().enumerate().zip(ws.layers.iter_mut()) {
        if wanted(only, l) {
            let offset = cfg.coefficient_offset(l);
            let x = &x[offset..offset + cfg.layers[l].len()];
            jobs.push(InverseJob { plan, l, x: LayerInput::Ready(x), grid, scratch: work.wavelet });
        }
    }
    jobs.run(exec);
}

/// The PCG's update of the previous iteration, applied to the vectors `pending` names (see
/// [`Pending`]), fused with phase 1 on its result: per layer, the update of the layer's slice,
/// its piston off z (with `remove_piston`), then `grids_l = W^T z_l` while z_l is in cache.
/// The same element-wise arithmetic as the separate update pass and piston removal, one
/// phase fewer.
pub fn update_and_inverse_transform<E: Executor>(plan: &Operators, exec: &E, pending: Pending, ws: &mut Workspace) {
    let cfg = plan.config();
    let Pending { z, mz, iterate, step, inverse, remove_piston } = pending;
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
        let inverse = &inverse[offset..offset + len];
        let update = UpdateJob::new(z, mz, Iterate { p, q, c, r }, step, Some(inverse));
        let x = LayerInput::Updated { update, remove_piston };
        jobs.push(InverseJob { plan, l, x, grid, scratch: work.wavelet });
    }
    jobs.run(exec);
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
    pub inverse: &'b [f32],
    /// Remove each layer's piston from the new z.
    pub remove_piston: bool,
}

/// Phase 2 for every sensor.
pub fn sensors<E: Executor>(plan: &Operators, exec: &E, input: SensorInput, wfs: &mut [WfsWork]) {
    let mut jobs: Phase<SensorJob, MAX_WFS> = Phase::new();
    for (g, work) in wfs.iter_mut().enumerate() {
        jobs.push(SensorJob { plan, g, input, work });
    }
    jobs.run(exec);
}

/// Phase 3: `out_l = W sum_g P^T psi_g (+ alpha D x_l)` (every layer, or only one); with
/// `dots = (r, rho, mu)` (every layer, `x` given, [`dots_fuse`]) also the block partials `rho`
/// of `(r, x)` and `mu` of `(out, x)`, each layer job over its own blocks.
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
    let mut jobs: Phase<LayerJob, MAX_LAYERS> = Phase::new();
    let outs = per_layer(plan, out);
    let sensors = &ws.wfs[..];
    let (r, mut rho, mut mu) = match dots {
        Some((r, rho, mu)) => (Some(r), rho, mu),
        None => (None, &mut [][..], &mut [][..]),
    };
    for ((l, out), work) in outs.into_iter().enumerate().zip(ws.layers.iter_mut()) {
        let len = cfg.layers[l].len();
        let offset = cfg.coefficient_offset(l);
        // This layer's blocks of the partials (the layers are whole blocks, `dots_fuse`).
        let blocks = block_count(len).min(rho.len()).min(mu.len());
        let (layer_rho, rest_rho) = core::mem::take(&mut rho).split_at_mut(blocks);
        let (layer_mu, rest_mu) = core::mem::take(&mut mu).split_at_mut(blocks);
        (rho, mu) = (rest_rho, rest_mu);
        if wanted(only, l) {
            let x = x.map(|x| &x[offset..offset + len]);
            let dots = r.map(|r| LayerDots { r: &r[offset..offset + len], rho: layer_rho, mu: layer_mu });
            jobs.push(LayerJob { plan, l, sensors, work, x, out, dots });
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
