//! The step as a fixed list of dispatches (kernel, parameters, workgroups), built once from the
//! packed plan, in the order of the core's `Plan::step`: right-hand side, warm restart, the
//! PCG iterations (preconditioner, M, the fused dot products, the scalars, the fused update),
//! fitting, control, commit or reset, residual norm. Every step records the same list into one
//! command buffer; only the slopes and the status words are written before it.

use crate::upload::{FitSet, LeastSquaresUpload, List, Upload};
use fewha_core::internals::reduce::block_count;
use fewha_core::{Config, LoopMode};

/// The kernels, one per entry point of `kernels.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    PropX,
    PropY,
    PropYt,
    PropXt,
    ShForward,
    CopyMeasured,
    NoiseSelect,
    NoiseFinish,
    NoiseBlocks,
    ShAdjoint,
    DwtColumns,
    DwtRows,
    IdwtRows,
    IdwtColumns,
    Copy,
    LayerOut,
    Precondition,
    Restart,
    DotPair,
    PcgScalars,
    PcgUpdate,
    Control,
    Commit,
    ResetWarmStart,
    ResidualNorm,
    MaskWeight,
    FitInit,
    FitStart,
    FitCheck,
    FitAlpha,
    FitUpdate,
    FitBeta,
    FitDirection,
}

impl Kernel {
    /// Every kernel, in declaration order (`kernel as usize` is its index here and in the
    /// reconstructor's pipelines).
    pub const ALL: [Kernel; 33] = [
        Kernel::PropX,
        Kernel::PropY,
        Kernel::PropYt,
        Kernel::PropXt,
        Kernel::ShForward,
        Kernel::CopyMeasured,
        Kernel::NoiseSelect,
        Kernel::NoiseFinish,
        Kernel::NoiseBlocks,
        Kernel::ShAdjoint,
        Kernel::DwtColumns,
        Kernel::DwtRows,
        Kernel::IdwtRows,
        Kernel::IdwtColumns,
        Kernel::Copy,
        Kernel::LayerOut,
        Kernel::Precondition,
        Kernel::Restart,
        Kernel::DotPair,
        Kernel::PcgScalars,
        Kernel::PcgUpdate,
        Kernel::Control,
        Kernel::Commit,
        Kernel::ResetWarmStart,
        Kernel::ResidualNorm,
        Kernel::MaskWeight,
        Kernel::FitInit,
        Kernel::FitStart,
        Kernel::FitCheck,
        Kernel::FitAlpha,
        Kernel::FitUpdate,
        Kernel::FitBeta,
        Kernel::FitDirection,
    ];

    /// The WGSL entry point.
    pub fn entry(self) -> &'static str {
        match self {
            Kernel::PropX => "prop_x",
            Kernel::PropY => "prop_y",
            Kernel::PropYt => "prop_yt",
            Kernel::PropXt => "prop_xt",
            Kernel::ShForward => "sh_forward",
            Kernel::CopyMeasured => "copy_measured",
            Kernel::NoiseSelect => "noise_select",
            Kernel::NoiseFinish => "noise_finish",
            Kernel::NoiseBlocks => "noise_blocks",
            Kernel::ShAdjoint => "sh_adjoint",
            Kernel::DwtColumns => "dwt_columns",
            Kernel::DwtRows => "dwt_rows",
            Kernel::IdwtRows => "idwt_rows",
            Kernel::IdwtColumns => "idwt_columns",
            Kernel::Copy => "copy",
            Kernel::LayerOut => "layer_out",
            Kernel::Precondition => "precondition",
            Kernel::Restart => "restart",
            Kernel::DotPair => "dot_pair",
            Kernel::PcgScalars => "pcg_scalars",
            Kernel::PcgUpdate => "pcg_update",
            Kernel::Control => "control",
            Kernel::Commit => "commit",
            Kernel::ResetWarmStart => "reset_warm_start",
            Kernel::ResidualNorm => "residual_norm",
            Kernel::MaskWeight => "mask_weight",
            Kernel::FitInit => "fit_init",
            Kernel::FitStart => "fit_start",
            Kernel::FitCheck => "fit_check",
            Kernel::FitAlpha => "fit_alpha",
            Kernel::FitUpdate => "fit_update",
            Kernel::FitBeta => "fit_beta",
            Kernel::FitDirection => "fit_direction",
        }
    }
}

/// One dispatch.
#[derive(Clone, Copy, Debug)]
pub struct Dispatch {
    pub kernel: Kernel,
    pub params: [u32; 16],
    pub groups: [u32; 3],
}

const NONE: u32 = u32::MAX;
const GROUP: u32 = 64;

fn groups_for(elements: u32) -> u32 {
    elements.div_ceil(GROUP).max(1)
}

struct Builder<'u> {
    up: &'u Upload,
    out: Vec<Dispatch>,
}

impl Builder<'_> {
    fn push(&mut self, kernel: Kernel, params: &[u32], groups: [u32; 3]) {
        let mut p = [0u32; 16];
        p[..params.len()].copy_from_slice(params);
        self.out.push(Dispatch { kernel, params: p, groups });
    }

    /// A kernel over the records of `list`, `extent` elements each (workgroup z = record).
    fn over(&mut self, kernel: Kernel, list: List, extent: u32, extra: &[u32]) {
        if list.len == 0 {
            return;
        }
        let mut params = vec![list.at, list.len];
        params.extend_from_slice(extra);
        self.push(kernel, &params, [groups_for(extent), 1, list.len]);
    }

    fn vector(&mut self, kernel: Kernel, params: &[u32]) {
        self.push(kernel, params, [groups_for(params[0]), 1, 1]);
    }

    /// Wavelet passes of every layer on `data`, forward (levels ascending) or inverse.
    fn wavelet(&mut self, data: usize, inverse: bool) {
        let up = self.up;
        let (layers, ext) = (up.lists.layers, up.extents);
        let base = [data as u32, up.work.wavelet as u32];
        let pass = |b: &mut Self, kernel, level: u32, extent| {
            b.over(kernel, layers, extent, &[base[0], base[1], level, up.filters, up.taps]);
        };
        if inverse {
            for level in (0..ext.levels).rev() {
                pass(self, Kernel::IdwtRows, level, ext.layer);
                pass(self, Kernel::IdwtColumns, level, ext.layer);
            }
        } else {
            for level in 0..ext.levels {
                pass(self, Kernel::DwtColumns, level, ext.layer / 2);
                pass(self, Kernel::DwtRows, level, ext.layer / 2);
            }
        }
    }

    /// Phase 2 after the sensors' slopes are in place: C^-1, Gamma^T.
    fn noise_and_adjoint(&mut self) {
        let (wfs, ext) = (self.up.lists.wfs, self.up.extents);
        if wfs.len == 0 {
            return;
        }
        let select = [ext.slope_blocks.max(1), 2, wfs.len];
        self.push(Kernel::NoiseSelect, &[wfs.at, wfs.len, 0], select);
        self.over(Kernel::NoiseFinish, wfs, 2 * ext.subapertures, &[0]);
        if ext.elongated {
            // Pi B Pi: the blocks, then the second selection and projection.
            self.over(Kernel::NoiseBlocks, wfs, ext.subapertures, &[]);
            self.push(Kernel::NoiseSelect, &[wfs.at, wfs.len, 1], select);
            self.over(Kernel::NoiseFinish, wfs, 2 * ext.subapertures, &[1]);
        }
        self.over(Kernel::ShAdjoint, wfs, ext.nodes, &[]);
    }

    /// Phase 3: `out = W (sum_g P^T psi_g) (+ D x)`.
    fn layers(&mut self, x: Option<usize>, out: usize) {
        let up = self.up;
        let (l, ext, work) = (up.lists, up.extents, &up.work);
        self.over(Kernel::PropYt, l.layer_pairs, ext.layer_pair, &[]);
        self.over(Kernel::PropXt, l.layers, ext.layer, &[work.acc as u32]);
        self.wavelet(work.acc, false);
        let x = x.map_or(NONE, |x| x as u32);
        self.vector(Kernel::LayerOut, &[ext.coefficients, work.acc as u32, x, out as u32, up.prior]);
    }

    /// `grids = W^T x` for every layer.
    fn inverse_transform(&mut self, x: usize) {
        let work = &self.up.work;
        self.vector(Kernel::Copy, &[self.up.extents.coefficients, x as u32, work.grids as u32]);
        self.wavelet(work.grids, true);
    }

    /// `out = M x`.
    fn system(&mut self, x: usize, out: usize) {
        let (l, ext) = (self.up.lists, self.up.extents);
        self.inverse_transform(x);
        self.over(Kernel::PropX, l.layer_pairs, ext.layer_pair, &[]);
        self.over(Kernel::PropY, l.wfs_units, ext.nodes, &[]);
        self.over(Kernel::ShForward, l.wfs, ext.subapertures, &[0]);
        self.noise_and_adjoint();
        self.layers(Some(x), out);
    }
}

impl Builder<'_> {
    /// `out = A v` of the least-squares fit: forward from the pairs of `pairs` (source v) into
    /// the waves, weighted and masked, then the transposed pairs into `out`.
    fn fit_operator(&mut self, fit: &LeastSquaresUpload, forward: &FitSet, out: usize) {
        let ext = self.up.extents;
        self.over(Kernel::PropX, forward.pairs, fit.pair_extent, &[]);
        self.over(Kernel::PropY, forward.units, fit.points, &[]);
        self.over(Kernel::MaskWeight, fit.wave_records, fit.points, &[]);
        self.over(Kernel::PropYt, fit.from_p.pairs, fit.pair_extent, &[]);
        self.over(Kernel::PropXt, fit.from_p.mirrors, ext.actuators, &[out as u32]);
    }

    /// The least-squares fit (after `grids = W^T c`), as `fewha_core::internals::solver::least_squares`.
    fn least_squares(&mut self, fit: &LeastSquaresUpload, cfg: &Config) {
        let n = self.up.extents.commands;
        let blocks = block_count(n as usize) as u32;
        let u = |v: usize| v as u32;
        let [pa, pb] = fit.partials.map(u);
        let sc = u(fit.scalars);
        // y = sum_t P^T (w_t mask P^L_t phi).
        self.over(Kernel::PropX, fit.layer_pairs, fit.layer_extent, &[]);
        self.over(Kernel::PropY, fit.target_units, fit.points, &[]);
        self.over(Kernel::MaskWeight, fit.target_records, fit.points, &[]);
        self.over(Kernel::PropYt, fit.from_x.pairs, fit.pair_extent, &[]);
        self.over(Kernel::PropXt, fit.from_x.mirrors, self.up.extents.actuators, &[u(fit.y)]);
        // r = y - A x; p = r; rr.
        self.fit_operator(fit, &fit.from_x, fit.q);
        self.vector(Kernel::FitInit, &[n, u(fit.y), u(fit.q), u(fit.r), u(fit.p)]);
        let dot = |b: &mut Self, x: usize, y: usize| {
            b.push(Kernel::DotPair, &[n, u(x), u(y), u(x), u(y), pa, pb], [blocks.max(1), 1, 1]);
        };
        dot(self, fit.r, fit.r);
        self.push(
            Kernel::FitStart,
            &[blocks, pa, sc, fewha_core::internals::solver::least_squares::CONVERGED.to_bits()],
            [1, 1, 1],
        );
        for _ in 0..fit.iterations {
            self.push(Kernel::FitCheck, &[0, 0, sc], [1, 1, 1]);
            self.fit_operator(fit, &fit.from_p, fit.q);
            dot(self, fit.p, fit.q);
            self.push(Kernel::FitAlpha, &[blocks, pa, sc], [1, 1, 1]);
            self.vector(Kernel::FitUpdate, &[n, u(fit.x), u(fit.r), u(fit.p), u(fit.q), sc]);
            dot(self, fit.r, fit.r);
            self.push(Kernel::FitBeta, &[blocks, pa, sc], [1, 1, 1]);
            self.vector(Kernel::FitDirection, &[n, u(fit.r), u(fit.p), sc]);
        }
        let _ = cfg;
        // a~ = x.
        self.vector(Kernel::Copy, &[n, u(fit.x), u(self.up.work.fit)]);
    }
}

/// The dispatches of one step.
pub fn step(cfg: &Config, up: &Upload) -> Vec<Dispatch> {
    let mut b = Builder { up, out: Vec::new() };
    let (l, ext, work) = (up.lists, up.extents, &up.work);
    let n = ext.coefficients;
    let blocks = block_count(n as usize) as u32;
    let [rho_at, mu_at] = work.partials.map(|p| p as u32);
    let u = |v: usize| v as u32;

    // Right-hand side into z, then the warm restart.
    match cfg.control.loop_mode {
        LoopMode::Closed => {
            b.over(Kernel::PropX, l.mirror_pairs, ext.mirror_pair, &[]);
            b.over(Kernel::PropY, l.mirror_units, ext.nodes, &[]);
            b.over(Kernel::ShForward, l.wfs, ext.subapertures, &[1]);
        }
        LoopMode::Open => b.over(Kernel::CopyMeasured, l.wfs, 2 * ext.subapertures, &[]),
    }
    b.noise_and_adjoint();
    b.layers(None, work.z);
    b.vector(Kernel::Restart, &[n, u(work.z), u(work.b), u(work.r)]);

    // PCG.
    for it in 0..cfg.solver.iterations {
        b.vector(Kernel::Precondition, &[n, u(work.r), u(work.z), up.inverse_preconditioner]);
        b.system(work.z, work.mz);
        b.push(
            Kernel::DotPair,
            &[n, u(work.r), u(work.z), u(work.mz), u(work.z), rho_at, mu_at],
            [blocks.max(1), 1, 1],
        );
        b.push(Kernel::PcgScalars, &[blocks, rho_at, mu_at, it, u(work.scalars)], [1, 1, 1]);
        let first = u32::from(it == 0);
        b.vector(
            Kernel::PcgUpdate,
            &[n, u(work.z), u(work.mz), u(work.p), u(work.q), u(work.c), u(work.r), u(work.scalars), first],
        );
    }

    // Fitting a~ = F W^T c (or the least-squares fit), control, commit or reset, residual norm.
    b.inverse_transform(work.c);
    match &up.fit {
        Some(fit) => b.least_squares(fit, cfg),
        None => {
            b.over(Kernel::PropX, l.fit_pairs, ext.fit_pair, &[]);
            b.over(Kernel::PropY, l.dm_units, ext.actuators, &[]);
        }
    }
    let gain = cfg.control.gain;
    let keep = 1.0 - gain;
    let closed = u32::from(cfg.control.loop_mode == LoopMode::Closed);
    let c = ext.commands;
    b.vector(Kernel::Control, &[c, u(work.fit), u(work.a0), u(work.a1), gain.to_bits(), keep.to_bits(), closed]);
    b.vector(Kernel::Commit, &[c, u(work.fit), u(work.a0), u(work.a1)]);
    b.vector(Kernel::ResetWarmStart, &[n, u(work.c), u(work.r), u(work.b)]);
    if let Some(fit) = &up.fit {
        let x = fit.x as u32;
        b.vector(Kernel::ResetWarmStart, &[c, x, x, x]);
    }
    b.push(Kernel::DotPair, &[n, u(work.r), u(work.r), u(work.r), u(work.r), rho_at, mu_at], [blocks.max(1), 1, 1]);
    b.push(Kernel::ResidualNorm, &[blocks, rho_at], [1, 1, 1]);
    b.out
}

#[cfg(test)]
mod tests {
    #[test]
    fn all_lists_the_kernels_in_declaration_order() {
        for (i, k) in super::Kernel::ALL.iter().enumerate() {
            assert_eq!(*k as usize, i, "{k:?}");
        }
    }
}
