//! The preconditioned conjugate gradient of the paper's Algorithm 2, warm-started.
//!
//! Per iteration: `z = J^-1 r` (fused into the previous iteration's update after the first),
//! then with `control.remove_piston` each layer's piston taken out of z (`Pi J^-1 Pi`,
//! docs/design.md §3.10); `s = M z` (the only application of M); `rho = (r, z)` and
//! `mu = (s, z)`, formed by the layer jobs of `M z` when the layers are whole reduction blocks
//! (otherwise by one fused pass; the same partials either way); then
//!
//! ```text
//! iteration 0: beta = 0,               alpha = rho / mu
//! iteration k: beta = rho / rho_old,   alpha = rho / (mu - rho beta / alpha_old)
//! ```
//!
//! (`mu - rho beta / alpha_old = (p, M p)` by conjugacy), and one fused pass
//! `p = z + beta p; q = s + beta q; c += alpha p; r -= alpha q` (q = M p carried recursively).
//! Before the last iteration that pass, the next `z = J^-1 r` and its piston removal run per
//! layer inside the next iteration's first phase of `M z`, right before `W^T z` of the same
//! layer (one phase fewer per iteration; the same element-wise arithmetic).
//! The PCG's `alpha` is not the prior weight alpha. `r` is the carried residual; it is not
//! recomputed from `b - M c`.
//!
//! A breakdown (non-finite rho, mu or denominator, or a non-positive denominator) stops the
//! iteration before it touches c or r and is reported; `rho = 0` means r = 0 exactly, a
//! converged solve, and stops without error.

use super::piston::remove_layer_pistons;
use super::system::{dots_fuse, inverse_transform, system_after_inverse, update_and_inverse_transform, Pending};
use super::vector::{dot_pair, precondition, update, Iterate};
use super::workspace::{PcgWork, Workspace};
use crate::executor::Executor;
use crate::reduce::combine;
use crate::tables::{BlockConstants, Operators};

/// Why the PCG stopped early.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Breakdown {
    /// rho, mu or the step denominator was NaN or infinite.
    NonFinite {
        /// The iteration (from 0) that broke down.
        iteration: u32,
    },
    /// The curvature `(p, M p)` or `(r, J^-1 r)` was not positive: M or J is not SPD
    /// numerically.
    NonPositive {
        /// The iteration (from 0) that broke down.
        iteration: u32,
    },
}

/// What a PCG run did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PcgInfo {
    /// Iterations completed (updates of c and r).
    pub iterations: u32,
    /// Set when the run stopped on a breakdown.
    pub breakdown: Option<Breakdown>,
}

/// Runs `iterations` PCG iterations on `M c = b`, M the system operator of `operators` and
/// `inverse` the preconditioner J^-1, from `c` with carried residual `r`; with a `tolerance`
/// above 0 it stops early, converged, at the first iteration whose preconditioned residual
/// `sqrt((r, z))` is at most `tolerance` times the first iteration's.
#[allow(clippy::too_many_arguments)]
pub fn solve<E: Executor>(
    operators: &Operators,
    inverse: BlockConstants,
    exec: &E,
    c: &mut [f32],
    r: &mut [f32],
    pcg: &mut PcgWork,
    ws: &mut Workspace,
    iterations: u32,
    tolerance: f32,
) -> PcgInfo {
    let blocks = pcg.dot_partials.len() / 2;
    let mut rho_first = 0.0f32;
    let mut rho_old = 0.0f32;
    let mut alpha_old = 0.0f32;
    // z = J^-1 r of the first iteration; every later one comes out of the previous update.
    let remove_piston = operators.config().control.remove_piston;
    let fused_dots = dots_fuse(operators);
    precondition(exec, inverse, r, pcg.z);
    if remove_piston {
        remove_layer_pistons(operators.config(), pcg.z);
    }
    // The update of iteration k runs inside iteration k + 1's first phase (with the next z, its
    // pistons removed, and W^T z per layer while in cache); the last one runs on its own.
    let mut pending: Option<(f32, f32, bool)> = None;
    for it in 0..iterations {
        match pending.take() {
            None => inverse_transform(operators, exec, pcg.z, ws, None),
            Some(step) => {
                let iterate = Iterate { p: &mut *pcg.p, q: &mut *pcg.q, c: &mut *c, r: &mut *r };
                let update = Pending { z: &mut *pcg.z, mz: pcg.mz, iterate, step, inverse, remove_piston };
                update_and_inverse_transform(operators, exec, update, ws);
            }
        }
        let (rho_partials, mu_partials) = pcg.dot_partials.split_at_mut(blocks);
        if fused_dots {
            system_after_inverse(operators, exec, pcg.z, pcg.mz, ws, Some((r, rho_partials, mu_partials)));
        } else {
            system_after_inverse(operators, exec, pcg.z, pcg.mz, ws, None);
            dot_pair(exec, (r, pcg.z), (pcg.mz, pcg.z), rho_partials, mu_partials);
        }
        let rho = combine(rho_partials);
        let mu = combine(mu_partials);
        let broken = |nonfinite: bool| PcgInfo {
            iterations: it,
            breakdown: Some(if nonfinite {
                Breakdown::NonFinite { iteration: it }
            } else {
                Breakdown::NonPositive { iteration: it }
            }),
        };
        if !rho.is_finite() || !mu.is_finite() {
            return broken(true);
        }
        if rho == 0.0 {
            return PcgInfo { iterations: it, breakdown: None };
        }
        if rho < 0.0 {
            return broken(false);
        }
        if it == 0 {
            rho_first = rho;
        } else if rho <= tolerance * tolerance * rho_first {
            return PcgInfo { iterations: it, breakdown: None };
        }
        let (beta, denominator) = if it == 0 {
            (0.0, mu)
        } else {
            let beta = rho / rho_old;
            (beta, mu - rho * beta / alpha_old)
        };
        if !denominator.is_finite() || !beta.is_finite() {
            return broken(true);
        }
        if denominator <= 0.0 {
            return broken(false);
        }
        let alpha = rho / denominator;
        if !alpha.is_finite() {
            return broken(true);
        }
        if it + 1 < iterations {
            pending = Some((alpha, beta, it == 0));
        } else {
            let v = Iterate { p: &mut *pcg.p, q: &mut *pcg.q, c: &mut *c, r: &mut *r };
            update(exec, pcg.z, pcg.mz, v, (alpha, beta, it == 0));
        }
        rho_old = rho;
        alpha_old = alpha;
    }
    PcgInfo { iterations, breakdown: None }
}
