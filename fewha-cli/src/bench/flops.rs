//! The exact floating-point operation count of one reconstruction step, kernel by kernel,
//! from the plan's own tables (source rows each interpolation touches, illuminated cells of
//! each sensor). Additions, subtractions and multiplications count one each; selects and
//! copies count none. Mirrors the kernels of `fewha-core` (see each kernel's docs).

use fewha_core::config::LoopMode;
use fewha_core::internals::operators::propagation::Separable;
use fewha_core::internals::reduce::BLOCK;
use fewha_core::Plan;

/// Flops of one step, by operator.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepFlops {
    /// Wavelet transforms W and W^T.
    pub wavelet: u64,
    /// Propagations P, P^T, P^DM and fitting.
    pub propagation: u64,
    /// Shack-Hartmann Gamma and Gamma^T.
    pub shack_hartmann: u64,
    /// Noise weighting, prior, vector updates, dot products, control law.
    pub vector: u64,
}

impl StepFlops {
    /// All flops.
    pub fn total(&self) -> u64 {
        self.wavelet + self.propagation + self.shack_hartmann + self.vector
    }
}

/// One W or W^T on an n x n grid: per level of side s, two passes of 2 F flops per output.
pub fn wavelet_flops(n: usize, levels: u32, taps: usize) -> u64 {
    (0..levels).map(|l| 4 * taps as u64 * ((n >> l) as u64).pow(2)).sum()
}

fn rows_used(p: &Separable) -> u64 {
    match (p.y.index.first(), p.y.index.last()) {
        (Some(a), Some(b)) => (*b - *a + 2) as u64,
        _ => 0,
    }
}

/// `P x` (assigned) or `+=` (accumulated): x pass 3 per point on the rows used, y pass 3 (+1).
pub fn propagation_flops(p: &Separable, accumulate: bool) -> u64 {
    let (nx, ny) = (p.x.len() as u64, p.y.len() as u64);
    rows_used(p) * nx * 3 + ny * nx * (3 + accumulate as u64)
}

/// `acc += P^T y`: 4 per point in each transposed pass.
pub fn adjoint_flops(p: &Separable) -> u64 {
    let (nx, ny) = (p.x.len() as u64, p.y.len() as u64);
    ny * nx * 4 + rows_used(p) * nx * 4
}

/// A block-tree sum over n values: n - 1 adds per block, one add per block to combine.
fn sum_flops(n: u64) -> u64 {
    let blocks = n.div_ceil(BLOCK as u64);
    blocks * (BLOCK as u64 - 1) + blocks
}

/// The flops of one step of `plan` (a good frame, all iterations run).
pub fn step_flops(plan: &Plan) -> StepFlops {
    let cfg = plan.config();
    let taps = cfg.basis.wavelet.taps();
    let n_coef = cfg.coefficient_len() as u64;
    let mut f = StepFlops::default();
    let wavelets: u64 = cfg
        .layers
        .iter()
        .enumerate()
        .map(|(l, layer)| wavelet_flops(layer.size as usize, cfg.levels_of(l), taps))
        .sum();

    // Per sensor: Gamma (10 per illuminated cell, 2 per active subaperture), Gamma^T (20 per
    // illuminated cell: 5 per cell corner), C^-1 (TT sums and subtractions, the weight or the
    // elongated spot's blocks).
    let mut sensor_core = 0u64;
    let mut sh = 0u64;
    for g in 0..cfg.wfs.len() {
        let cells = plan.operators().illuminated(g).iter().filter(|c| **c != 0).count() as u64;
        let active = plan.active_count(g) as u64;
        let n = (cfg.wfs[g].subapertures as u64).pow(2);
        sh += 10 * cells + 2 * active + 20 * cells;
        let tt = if cfg.wfs[g].tip_tilt_blind { 2 * (sum_flops(n) + 1 + n) } else { 0 };
        // Round spot: the weight on 2n slopes; elongated: the 2 x 2 blocks (6 per
        // subaperture) and the second projection.
        sensor_core += if cfg.wfs[g].elongation.is_some() { 2 * tt + 6 * n } else { tt + 2 * n };
    }
    let forward: u64 = (0..cfg.wfs.len())
        .map(|g| {
            (0..cfg.layers.len()).map(|l| propagation_flops(&plan.operators().propagation(g, l), l > 0)).sum::<u64>()
        })
        .sum();
    let adjoint: u64 = (0..cfg.wfs.len())
        .map(|g| (0..cfg.layers.len()).map(|l| adjoint_flops(&plan.operators().propagation(g, l))).sum::<u64>())
        .sum();

    // M: W^T, P, Gamma, C, Gamma^T, P^T, W, alpha D c (2 per coefficient).
    let m_wavelet = 2 * wavelets;
    let m_propagation = forward + adjoint;
    let m_vector = sensor_core + 2 * n_coef;
    let iterations = cfg.solver.iterations as u64;
    // PCG per iteration: z = J^-1 r (1), two dots (2 multiplies + the tree sums), update (8).
    let pcg_vector = n_coef + 2 * (n_coef + sum_flops(n_coef)) + 8 * n_coef;
    f.wavelet += iterations * m_wavelet;
    f.propagation += iterations * m_propagation;
    f.shack_hartmann += iterations * sh;
    f.vector += iterations * (m_vector + pcg_vector);

    // Right-hand side: pseudo-open-loop slopes (closed loop), C, Gamma^T, P^T, W.
    let closed = cfg.control.loop_mode == LoopMode::Closed;
    for g in 0..cfg.wfs.len() {
        let cells = plan.operators().illuminated(g).iter().filter(|c| **c != 0).count() as u64;
        let active = plan.active_count(g) as u64;
        if closed {
            f.propagation += (0..cfg.dms.len())
                .map(|m| propagation_flops(&plan.operators().mirror_propagation(g, m), m > 0))
                .sum::<u64>();
            f.shack_hartmann += 10 * cells + 2 * active;
            f.vector += cfg.wfs[g].slope_len() as u64;
        }
        f.shack_hartmann += 20 * cells;
    }
    f.vector += sensor_core;
    f.propagation += adjoint;
    f.wavelet += wavelets;
    // Warm restart (2 per coefficient), fitting (W^T and the fitting interpolations), control
    // (3 per command), residual norm (one dot pair).
    f.vector += 2 * n_coef;
    f.wavelet += wavelets;
    for m in 0..cfg.dms.len() {
        f.propagation += cfg
            .fit_layers(m)
            .enumerate()
            .map(|(i, l)| propagation_flops(&plan.operators().fitting(m, l), i > 0))
            .sum::<u64>();
    }
    let n_act = cfg.command_len() as u64;
    // The least-squares fit (L > M): the targets (layers forward, mask and weight, mirrors
    // transposed), then A x and, per CG iteration, A p (mirrors forward, mask and weight,
    // transposed), the dot products (2 n + tree each) and the updates (x, r: 4 n; p: 2 n).
    if let fewha_core::Mode::McaoFit { directions, iterations, .. } = cfg.mode {
        let points = (cfg.fit_grid_side() * cfg.fit_grid_side()) as u64;
        let (mut layers_forward, mut mirrors_forward, mut mirrors_adjoint) = (0u64, 0u64, 0u64);
        for t in 0..directions.len() {
            for l in 0..cfg.layers.len() {
                layers_forward += propagation_flops(&plan.operators().direction_layer_propagation(t, l), l > 0);
            }
            for m in 0..cfg.dms.len() {
                mirrors_forward += propagation_flops(&plan.operators().direction_mirror_propagation(t, m), m > 0);
                mirrors_adjoint += adjoint_flops(&plan.operators().direction_mirror_propagation(t, m));
            }
        }
        let mask = directions.len() as u64 * points;
        let dot = 2 * n_act + sum_flops(n_act);
        let operator = mirrors_forward + mirrors_adjoint;
        f.propagation += layers_forward + mirrors_adjoint + (1 + iterations as u64) * operator;
        f.vector += (2 + iterations as u64) * mask + n_act + dot + iterations as u64 * (2 * dot + 6 * n_act);
    }
    f.vector += if closed { 3 * n_act } else { 4 * n_act } + 2 * (n_coef + sum_flops(n_coef));
    f
}
