//! The step as a fixed list of dispatches (kernel, arguments, workgroups), built once from the
//! packed plan, in the order of the core's `Plan::step`: right-hand side, warm restart, the
//! PCG iterations (preconditioner and the layers' pistons, M, the fused dot products, the
//! scalars, the fused update), fitting, control, the mirrors' pistons, commit or reset,
//! residual norm. Every step records the same list into one command buffer; only the slopes
//! and the status words are written before it.
//!
//! Every dispatch is made through its kernel's constructor in [`crate::abi::call`], with the
//! kernel's argument struct (named fields, packed into the uniform slot by the abi).

use crate::abi::{
    self, call, Call, CommitArgs, ControlArgs, CopyArgs, DotPairArgs, FitDirectionArgs, FitInitArgs, FitScalarsArgs,
    FitStartArgs, FitUpdateArgs, LayerOutArgs, NoiseArgs, PcgScalarsArgs, PcgUpdateArgs, PistonRemoveArgs,
    PistonSumArgs, PreconditionArgs, PropXtArgs, RecordsArgs, ResetArgs, ResidualNormArgs, RestartArgs, ShForwardArgs,
    WaveletArgs, ARG_WORDS,
};
use crate::upload::{FitSet, LeastSquaresUpload, List, Upload};
use fewha_core::internals::piston;
use fewha_core::internals::reduce::{block_count, Region};
use fewha_core::{Config, LoopMode};

pub use crate::abi::Kernel;

/// One dispatch.
#[derive(Clone, Copy, Debug)]
pub struct Dispatch {
    /// The kernel.
    pub kernel: Kernel,
    /// Its argument slot.
    pub args: [u32; ARG_WORDS],
    /// Workgroups (x, y, z).
    pub groups: [u32; 3],
}

fn groups_for(elements: u32) -> u32 {
    elements.div_ceil(abi::GROUP).max(1)
}

fn u(v: usize) -> u32 {
    v as u32
}

struct Builder<'u> {
    up: &'u Upload,
    out: Vec<Dispatch>,
}

impl Builder<'_> {
    fn push(&mut self, call: Call, groups: [u32; 3]) {
        self.out.push(Dispatch { kernel: call.kernel, args: call.args, groups });
    }

    /// A kernel over the records of `list`, `extent` elements each (workgroup z = record);
    /// `call` gets the list's offset and length.
    fn over(&mut self, list: List, extent: u32, call: impl FnOnce(u32, u32) -> Call) {
        if list.len == 0 {
            return;
        }
        self.push(call(list.at, list.len), [groups_for(extent), 1, list.len]);
    }

    /// A kernel over the records of `list` with no other argument.
    fn records(&mut self, kernel: fn(RecordsArgs) -> Call, list: List, extent: u32) {
        self.over(list, extent, |list, count| kernel(RecordsArgs { list, count }));
    }

    /// An element-wise kernel over `n` elements (`call` gets `n`).
    fn vector(&mut self, n: u32, call: impl FnOnce(u32) -> Call) {
        self.push(call(n), [groups_for(n), 1, 1]);
    }

    /// Removes the mean of `region` of the vector at `x` (a layer's piston or a mirror's),
    /// through the piston partials.
    fn remove_piston(&mut self, x: usize, region: Region) {
        let partials = u(self.up.work.piston_partials);
        let (x, side, stride) = (u(x), region.side as u32, region.stride as u32);
        let blocks = block_count(region.count()) as u32;
        self.push(call::piston_sum(PistonSumArgs { x, side, stride, partials }), [blocks.max(1), 1, 1]);
        let inverse_count = piston::reciprocal(region.count()).to_bits();
        let args = PistonRemoveArgs { x, side, stride, partials, blocks, inverse_count };
        self.vector(region.count() as u32, |_| call::piston_remove(args));
    }

    /// A one-thread kernel.
    fn single(&mut self, call: Call) {
        self.push(call, [1, 1, 1]);
    }

    /// The block partials of two dot products of `args.n` elements.
    fn dot_pair(&mut self, args: DotPairArgs) {
        let blocks = block_count(args.n as usize) as u32;
        self.push(call::dot_pair(args), [blocks.max(1), 1, 1]);
    }

    /// Wavelet passes of every layer on `data`, forward (levels ascending) or inverse.
    fn wavelet(&mut self, data: usize, inverse: bool) {
        let up = self.up;
        let (layers, ext) = (up.lists.layers, up.extents);
        let pass = |b: &mut Self, kernel: fn(WaveletArgs) -> Call, level: u32, extent| {
            b.over(layers, extent, |list, count| {
                let (data, scratch, filters, taps) = (u(data), u(up.work.wavelet), up.filters, up.taps);
                kernel(WaveletArgs { list, count, data, scratch, level, filters, taps })
            });
        };
        if inverse {
            for level in (0..ext.levels).rev() {
                pass(self, call::idwt_rows, level, ext.layer);
                pass(self, call::idwt_columns, level, ext.layer);
            }
        } else {
            for level in 0..ext.levels {
                pass(self, call::dwt_columns, level, ext.layer / 2);
                pass(self, call::dwt_rows, level, ext.layer / 2);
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
        let (list, count) = (wfs.at, wfs.len);
        let finish = |second| move |list, count| call::noise_finish(NoiseArgs { list, count, second });
        self.push(call::noise_select(NoiseArgs { list, count, second: 0 }), select);
        self.over(wfs, 2 * ext.subapertures, finish(0));
        if ext.elongated {
            // Elongated spots: u = B s, then the sums of u and, for a tip-tilt-blind sensor, the
            // exact MAP weight's tip-tilt term u - B T G^-1 T^T u.
            self.records(call::noise_blocks, wfs, ext.subapertures);
            self.push(call::noise_select(NoiseArgs { list, count, second: 1 }), select);
            self.over(wfs, 2 * ext.subapertures, finish(1));
        }
        self.records(call::sh_adjoint, wfs, ext.nodes);
    }

    /// Phase 3: `out = W (sum_g P^T psi_g) (+ D x)`.
    fn layers(&mut self, x: Option<usize>, out: usize) {
        let up = self.up;
        let (l, ext, acc) = (up.lists, up.extents, up.work.acc);
        self.records(call::prop_yt, l.layer_pairs, ext.layer_pair);
        self.over(l.layers, ext.layer, |list, count| call::prop_xt(PropXtArgs { list, count, out: u(acc) }));
        self.wavelet(acc, false);
        let x = x.map_or(abi::NONE, u);
        self.vector(ext.coefficients, |n| {
            call::layer_out(LayerOutArgs { n, acc: u(acc), x, out: u(out), prior: up.prior })
        });
    }

    /// `grids = W^T x` for every layer.
    fn inverse_transform(&mut self, x: usize) {
        let grids = self.up.grids.at(|r| r.layer_grids);
        self.vector(self.up.extents.coefficients, |n| call::copy(CopyArgs { n, src: u(x), dst: u(grids) }));
        self.wavelet(grids, true);
    }

    /// `out = M x`.
    fn system(&mut self, x: usize, out: usize) {
        let (l, ext) = (self.up.lists, self.up.extents);
        self.inverse_transform(x);
        self.records(call::prop_x, l.layer_pairs, ext.layer_pair);
        self.records(call::prop_y, l.wfs_units, ext.nodes);
        self.over(l.wfs, ext.subapertures, |list, count| {
            call::sh_forward(ShForwardArgs { list, count, add_measured: 0 })
        });
        self.noise_and_adjoint();
        self.layers(Some(x), out);
    }
}

impl Builder<'_> {
    /// `out = A v` of the least-squares fit: forward from the pairs of `pairs` (source v) into
    /// the waves, weighted and masked, then the transposed pairs into `out`.
    fn fit_operator(&mut self, fit: &LeastSquaresUpload, forward: &FitSet, out: usize) {
        let ext = self.up.extents;
        self.records(call::prop_x, forward.pairs, fit.pair_extent);
        self.records(call::prop_y, forward.units, fit.points);
        self.records(call::mask_weight, fit.wave_records, fit.points);
        self.records(call::prop_yt, fit.from_p.pairs, fit.pair_extent);
        self.over(fit.from_p.mirrors, ext.actuators, |list, count| {
            call::prop_xt(PropXtArgs { list, count, out: u(out) })
        });
    }

    /// The least-squares fit (after `grids = W^T c`), as `fewha_core::internals::solver::least_squares`.
    fn least_squares(&mut self, fit: &LeastSquaresUpload) {
        let n = self.up.extents.commands;
        let blocks = block_count(n as usize) as u32;
        let v = fit.work;
        let (partials, scalars) = (u(v.partials), u(v.scalars));
        // y = sum_t P^T (w_t mask P^L_t phi).
        self.records(call::prop_x, fit.layer_pairs, fit.layer_extent);
        self.records(call::prop_y, fit.target_units, fit.points);
        self.records(call::mask_weight, fit.target_records, fit.points);
        self.records(call::prop_yt, fit.from_x.pairs, fit.pair_extent);
        self.over(fit.from_x.mirrors, self.up.extents.actuators, |list, count| {
            call::prop_xt(PropXtArgs { list, count, out: u(v.y) })
        });
        // r = y - A x; p = r; rr.
        self.fit_operator(fit, &fit.from_x, v.q);
        self.vector(n, |n| call::fit_init(FitInitArgs { n, y: u(v.y), q: u(v.q), r: u(v.r), p: u(v.p) }));
        let spare = u(v.spare_partials);
        let dot = |b: &mut Self, x: usize, y: usize| {
            let (x, y) = (u(x), u(y));
            b.dot_pair(DotPairArgs { n, a: x, b: y, c: x, d: y, partials_ab: partials, partials_cd: spare });
        };
        dot(self, v.r, v.r);
        let converged = fewha_core::internals::solver::least_squares::CONVERGED.to_bits();
        self.single(call::fit_start(FitStartArgs { blocks, partials, scalars, converged }));
        let step = FitScalarsArgs { blocks, partials, scalars };
        for _ in 0..fit.iterations {
            self.single(call::fit_check(FitScalarsArgs { scalars, ..FitScalarsArgs::default() }));
            self.fit_operator(fit, &fit.from_p, v.q);
            dot(self, v.p, v.q);
            self.single(call::fit_alpha(step));
            self.vector(n, |n| {
                call::fit_update(FitUpdateArgs { n, x: u(fit.x), r: u(v.r), p: u(v.p), q: u(v.q), scalars })
            });
            dot(self, v.r, v.r);
            self.single(call::fit_beta(step));
            self.vector(n, |n| call::fit_direction(FitDirectionArgs { n, r: u(v.r), p: u(v.p), scalars }));
        }
        // a~ = x.
        let fitted = self.up.work.fit;
        self.vector(n, |n| call::copy(CopyArgs { n, src: u(fit.x), dst: u(fitted) }));
    }
}

/// The dispatches of one step.
pub fn step(cfg: &Config, up: &Upload) -> Vec<Dispatch> {
    let mut b = Builder { up, out: Vec::new() };
    let (l, ext, state, work) = (up.lists, up.extents, up.state, &up.work);
    let n = ext.coefficients;
    let blocks = block_count(n as usize) as u32;
    let (rho, mu) = up.pcg.dot_halves();
    let (rho, mu) = (u(rho), u(mu));
    // The core's PCG vectors: z = J^-1 r, M z, the direction p and q = M p.
    let pcg = &up.pcg;
    let (z, mz, p, q) = (pcg.at(|r| r.z), pcg.at(|r| r.mz), pcg.at(|r| r.p), pcg.at(|r| r.q));

    // Right-hand side into z, then the warm restart.
    match cfg.control.loop_mode {
        LoopMode::Closed => {
            b.records(call::prop_x, l.mirror_pairs, ext.mirror_pair);
            b.records(call::prop_y, l.mirror_units, ext.nodes);
            b.over(l.wfs, ext.subapertures, |list, count| {
                call::sh_forward(ShForwardArgs { list, count, add_measured: 1 })
            });
        }
        LoopMode::Open => b.records(call::copy_measured, l.wfs, 2 * ext.subapertures),
    }
    b.noise_and_adjoint();
    b.layers(None, z);
    b.vector(n, |n| call::restart(RestartArgs { n, b_new: u(z), b_old: u(state.b), r: u(state.r) }));

    // PCG (z = J^-1 r without the layers' pistons when they are removed).
    let remove_piston = cfg.control.remove_piston;
    let scalars = u(work.scalars);
    for iteration in 0..cfg.solver.iterations {
        let inverse = up.inverse_preconditioner;
        b.vector(n, |n| call::precondition(PreconditionArgs { n, r: u(state.r), z: u(z), inverse }));
        if remove_piston {
            for l in 0..cfg.layers.len() {
                let region = piston::layer_region(cfg, l);
                b.remove_piston(z + region.base, region);
            }
        }
        b.system(z, mz);
        let (r, z, mz) = (u(state.r), u(z), u(mz));
        b.dot_pair(DotPairArgs { n, a: r, b: z, c: mz, d: z, partials_ab: rho, partials_cd: mu });
        b.single(call::pcg_scalars(PcgScalarsArgs { blocks, rho, mu, iteration, scalars }));
        let first = u32::from(iteration == 0);
        let (p, q, c) = (u(p), u(q), u(state.c));
        b.vector(n, |n| call::pcg_update(PcgUpdateArgs { n, z, mz, p, q, c, r, scalars, first }));
    }

    // Fitting a~ = F W^T c (or the least-squares fit), control, commit or reset, residual norm.
    b.inverse_transform(state.c);
    match &up.fit {
        Some(fit) => b.least_squares(fit),
        None => {
            b.records(call::prop_x, l.fit_pairs, ext.fit_pair);
            b.records(call::prop_y, l.dm_units, ext.actuators);
        }
    }
    let gain = cfg.control.gain;
    let retain = cfg.control.retain(gain).to_bits();
    let closed = u32::from(cfg.control.loop_mode == LoopMode::Closed);
    let (fit, a0, a1) = (u(work.fit), u(state.a0), u(state.a1));
    b.vector(ext.commands, |n| call::control(ControlArgs { n, fit, a0, a1, gain: gain.to_bits(), retain, closed }));
    if remove_piston {
        for m in 0..cfg.dms.len() {
            b.remove_piston(work.fit + cfg.command_offset(m), piston::mirror_region(cfg, m));
        }
    }
    // Commit a good frame: the history one step older, oldest first (a commit whose `fit` is
    // its `a0` copies a0 into a1 alone), then a^(-1) = a^(0), a^(0) = fit.
    let slot = |k: usize| u(state.history + k * cfg.command_len());
    for k in (1..state.history_len).rev() {
        b.vector(ext.commands, |n| call::commit(CommitArgs { n, fit: slot(k - 1), a0: slot(k - 1), a1: slot(k) }));
    }
    let newest = if state.history_len == 0 { a0 } else { slot(0) };
    b.vector(ext.commands, |n| call::commit(CommitArgs { n, fit, a0, a1: newest }));
    b.vector(n, |n| call::reset_warm_start(ResetArgs { n, c: u(state.c), r: u(state.r), b: u(state.b) }));
    if let Some(fit) = &up.fit {
        let x = u(fit.x);
        b.vector(ext.commands, |n| call::reset_warm_start(ResetArgs { n, c: x, r: x, b: x }));
    }
    let r = u(state.r);
    b.dot_pair(DotPairArgs { n, a: r, b: r, c: r, d: r, partials_ab: rho, partials_cd: mu });
    b.single(call::residual_norm(ResidualNormArgs { blocks, partials: rho }));
    b.out
}
