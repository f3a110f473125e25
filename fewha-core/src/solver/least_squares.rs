//! The least-squares fit of MCAO with more layers than mirrors (docs/design.md §3.8): the commands a
//! minimise `sum_t w_t || mask (P^DM_t a - P^L_t phi) ||^2` over the optimisation directions t
//! on the pupil grid, by CG on the normal equations `A a = y`,
//!
//! ```text
//! A a = sum_t P^DM_t^T (w_t mask P^DM_t a),     y = sum_t P^DM_t^T (w_t mask P^L_t phi)
//! ```
//!
//! (mask is 0 or 1, so `mask w_t mask = w_t mask`), matrix-free, warm-started from the previous
//! step's fit. A is applied in two executor phases: per direction, `w_t mask sum_m P^DM_{t,m}
//! a_m` (mirrors in order); per mirror, `sum_t P^DM_{t,m}^T` of those (directions in order).
//! The CG itself (docs/design.md §3.9 sums):
//!
//! ```text
//! r = y - A x; p = r; rr = (r, r); rr0 = rr
//! repeat: stop if rr <= CONVERGED rr0 or not finite; q = A p; pq = (p, q); stop unless 0 < pq < inf;
//!         alpha = rr / pq; x = x + alpha p; r = r - alpha q; rr' = (r, r);
//!         beta = rr' / rr; p = r + beta p; rr = rr'
//! ```

use super::system::inverse_transform;
use super::workspace::{DirectionWork, DmWork, Workspace};
use crate::config::{Mode, MAX_DMS, MAX_FIT_DIRECTIONS};
use crate::executor::{Executor, Job, Phase};
use crate::reduce::dot;
use crate::tables::Operators;

/// The CG stops once `(r, r)` has fallen below this fraction of its initial value (a residual
/// reduced a million-fold, the limit of f32): iterating on rounding noise would diverge.
pub const CONVERGED: f32 = 1e-12;

/// What a direction job propagates.
#[derive(Clone, Copy)]
enum Source<'b> {
    /// The layer grids phi (into the direction's target).
    Layers(&'b [f32]),
    /// A command vector (into the direction's wave).
    Mirrors(&'b [f32]),
}

struct DirectionJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    t: usize,
    weight: f32,
    source: Source<'b>,
    work: &'b mut DirectionWork<'w>,
}

impl Job for DirectionJob<'_, '_, '_> {
    fn run(&mut self) {
        let plan = self.plan;
        let cfg = plan.config();
        let w = &mut *self.work;
        let out: &mut [f32] = match self.source {
            Source::Layers(grids) => {
                for (l, layer) in cfg.layers.iter().enumerate() {
                    let offset = cfg.coefficient_offset(l);
                    let grid = &grids[offset..offset + layer.len()];
                    plan.direction_layer_propagation(self.t, l).apply(grid, w.target, l > 0);
                }
                w.target
            }
            Source::Mirrors(a) => {
                for (m, dm) in cfg.dms.iter().enumerate() {
                    let offset = cfg.command_offset(m);
                    plan.direction_mirror_propagation(self.t, m).apply(&a[offset..offset + dm.len()], w.wave, m > 0);
                }
                w.wave
            }
        };
        let weight = self.weight;
        for (v, inside) in out.iter_mut().zip(plan.pupil_mask()) {
            *v = if *inside != 0 { weight * *v } else { 0.0 };
        }
    }
}

struct MirrorJob<'p, 'w, 'b> {
    plan: &'b Operators<'p>,
    m: usize,
    targets: bool,
    directions: &'b [DirectionWork<'w>],
    interp: &'b mut [f32],
    out: &'b mut [f32],
}

impl Job for MirrorJob<'_, '_, '_> {
    fn run(&mut self) {
        self.out.fill(0.0);
        for (t, d) in self.directions.iter().enumerate() {
            let input: &[f32] = if self.targets { d.target } else { d.wave };
            self.plan.direction_mirror_propagation(t, self.m).apply_adjoint(input, self.interp, self.out);
        }
    }
}

fn weights<'a>(plan: &Operators<'a>) -> &'a [f32] {
    match plan.config().mode {
        Mode::McaoFit { weights, .. } => weights,
        _ => &[],
    }
}

/// Per direction: `target_t` (from the grids) or `wave_t` (from commands `a`).
fn directions<E: Executor>(plan: &Operators, exec: &E, source: Source, work: &mut [DirectionWork]) {
    let w = weights(plan);
    let mut jobs: Phase<DirectionJob, MAX_FIT_DIRECTIONS> = Phase::new();
    for (t, work) in work.iter_mut().enumerate() {
        let weight = w.get(t).copied().unwrap_or(0.0);
        jobs.push(DirectionJob { plan, t, weight, source, work });
    }
    jobs.run(exec);
}

/// Per mirror: `out_m = sum_t P^DM_{t,m}^T (target_t or wave_t)`, directions in order.
fn mirrors<E: Executor>(
    plan: &Operators,
    exec: &E,
    targets: bool,
    out: &mut [f32],
    directions: &[DirectionWork],
    dms: &mut [DmWork],
) {
    let cfg = plan.config();
    let mut jobs: Phase<MirrorJob, MAX_DMS> = Phase::new();
    let mut rest: &mut [f32] = out;
    for (m, dm) in dms.iter_mut().enumerate() {
        let len = cfg.dms[m].len().min(rest.len());
        let (head, tail) = core::mem::take(&mut rest).split_at_mut(len);
        rest = tail;
        jobs.push(MirrorJob { plan, m, targets, directions, interp: &mut *dm.least_squares_interp, out: head });
    }
    jobs.run(exec);
}

/// The fit of one step: `x` (the previous fit, from the state) is improved in place by the CG
/// and copied into the mirrors' fitted commands `ws.dms[m].fitted`. Does nothing unless the mode
/// is [`Mode::McaoFit`].
pub fn fit<E: Executor>(plan: &Operators, exec: &E, c: &[f32], x: &mut [f32], ws: &mut Workspace) {
    let Mode::McaoFit { iterations, .. } = plan.config().mode else {
        return;
    };
    inverse_transform(plan, exec, c, ws, None);
    let f = &mut ws.least_squares;
    directions(plan, exec, Source::Layers(&*ws.grids), &mut ws.directions);
    mirrors(plan, exec, true, f.y, &ws.directions, &mut ws.dms);
    directions(plan, exec, Source::Mirrors(&*x), &mut ws.directions);
    mirrors(plan, exec, false, f.q, &ws.directions, &mut ws.dms);
    for (((r, p), y), q) in f.r.iter_mut().zip(f.p.iter_mut()).zip(f.y.iter()).zip(f.q.iter()) {
        *r = *y - *q;
        *p = *r;
    }
    let mut rr = dot(f.r, f.r);
    let converged = rr * CONVERGED;
    for _ in 0..iterations {
        if rr <= converged || !rr.is_finite() {
            break;
        }
        directions(plan, exec, Source::Mirrors(&*f.p), &mut ws.directions);
        mirrors(plan, exec, false, f.q, &ws.directions, &mut ws.dms);
        let pq = dot(f.p, f.q);
        if !(pq > 0.0 && pq.is_finite()) {
            break;
        }
        let alpha = rr / pq;
        for (((x, r), p), q) in x.iter_mut().zip(f.r.iter_mut()).zip(f.p.iter()).zip(f.q.iter()) {
            *x += alpha * *p;
            *r -= alpha * *q;
        }
        let next = dot(f.r, f.r);
        let beta = next / rr;
        for (p, r) in f.p.iter_mut().zip(f.r.iter()) {
            *p = *r + beta * *p;
        }
        rr = next;
    }
    let cfg = plan.config();
    for (m, dm) in ws.dms.iter_mut().enumerate() {
        let offset = cfg.command_offset(m);
        dm.fitted.copy_from_slice(&x[offset..offset + dm.fitted.len()]);
    }
}
