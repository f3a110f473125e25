//! The modified-Jacobi preconditioner J (docs/design.md §3.6), measured by probing.
//!
//! `J_lambda = alpha d_lambda + a_{l,j,o}`, where `a_{l,j,o}` approximates the diagonal of the
//! data term `W A^T C^-1 A W^T` on layer l, scale j, orientation o. For every (l, j, o) the
//! data term is applied to a few unit coefficients whose wavelets sit at `PROBE_RADIUS * D`
//! from the axis in the four directions +x, -x, +y, -y (inside the annular pupil, clear of
//! the central obstruction; at coarse scales several coincide and are probed once), and
//! their diagonal entries are averaged in f64. High scales end up dominated by alpha D, low
//! scales by the data term: the paper's low/high-frequency weighting. The plan stores J^-1.

use crate::executor::Serial;
use crate::solver::system::{inverse_transform, layers, sensors, SensorInput};
use crate::solver::workspace::carve;
use crate::tables::Operators;
use crate::wavelet;

/// Distance of the probed wavelets from the axis, as a fraction of the diameter.
pub const PROBE_RADIUS: f64 = 0.3;

/// Most blocks of any layer (n <= 8192: at most 13 levels, one spare).
const MAX_BLOCKS: usize = wavelet::block_count(14);

/// Writes J^-1 (by row band, as [`crate::tables::BlockConstants`] holds it) into `out`, probing with
/// `scratch`.
pub fn probe(plan: &Operators, scratch: &mut [f32], out: &mut [f32]) {
    let cfg = plan.config();
    let (pcg, mut ws) = carve(cfg, plan.layout(), scratch);
    let unit = pcg.z;
    let response = pcg.mz;
    for u in unit.iter_mut() {
        *u = 0.0;
    }
    let radius = PROBE_RADIUS * cfg.telescope.diameter as f64;
    let points = [(radius, 0.0), (-radius, 0.0), (0.0, radius), (0.0, -radius)];

    for (l, layer) in cfg.layers.iter().enumerate() {
        let n = layer.size as usize;
        let levels = cfg.levels_of(l);
        let period = n as f64 * layer.spacing as f64;
        let offset = cfg.coefficient_offset(l);
        let mut sums = [0.0f64; MAX_BLOCKS];
        let mut counts = [0u32; MAX_BLOCKS];

        // Every block of the Mallat layout: the approximation, then three detail quadrants
        // per level, each of side `side` at (row0, col0).
        let approx_side = n >> levels;
        let mut blocks = [(0usize, 0usize, approx_side); MAX_BLOCKS];
        let mut block_count = 1;
        for level in (1..=levels).rev() {
            let side = n >> level;
            for (r0, c0) in [(side, 0), (0, side), (side, side)] {
                if block_count < blocks.len() {
                    blocks[block_count] = (r0, c0, side);
                    block_count += 1;
                }
            }
        }

        for &(row0, col0, side) in &blocks[..block_count] {
            let mut probed = [(usize::MAX, usize::MAX); 4];
            for (p, &(x, y)) in points.iter().enumerate() {
                let index = |u: f64| {
                    let i = libm::floor((u / period + 0.5) * side as f64);
                    i.clamp(0.0, side as f64 - 1.0) as usize
                };
                let (r, c) = (row0 + index(y), col0 + index(x));
                if probed[..p].contains(&(r, c)) {
                    continue;
                }
                probed[p] = (r, c);
                let k = offset + r * n + c;
                unit[k] = 1.0;
                inverse_transform(plan, &Serial, unit, &mut ws, Some(l));
                sensors(plan, &Serial, SensorInput::Layers { grids: ws.grids, only: Some(l) }, &mut ws.wfs);
                layers(plan, &Serial, &mut ws, None, response, Some(l), None);
                unit[k] = 0.0;
                let block = wavelet::block_of(n, levels, r, c).min(MAX_BLOCKS - 1);
                sums[block] += response[k] as f64;
                counts[block] += 1;
            }
        }

        // By row band, as alpha D is stored: each value from its block's probes.
        let first = cfg.coefficient_band_offset(l);
        for (k, &d) in plan.prior().layer(l).iter().enumerate() {
            let (band, col) = (k / n, k % n);
            let block = wavelet::block_of(n, levels, wavelet::band_row(n, levels, band), col).min(MAX_BLOCKS - 1);
            let data = if counts[block] > 0 { sums[block] / counts[block] as f64 } else { 0.0 };
            let diagonal = d as f64 + data.max(0.0);
            out[first + k] = (1.0 / diagonal) as f32;
        }
    }
}
