//! Row blocks: the finer units of the operator phases for executors with more threads than
//! a phase has layers or sensors (docs/design.md §4.3).
//!
//! A layer's finest wavelet level is three quarters of its transform; its column pass and its
//! row pass are each split into blocks of output rows, every block a job with its own rows of
//! the output and its own part of the layer's interpolation scratch (free while the transform
//! runs). The coarser levels stay one job per layer. The kernels and the order of every sum
//! are those of the whole transform, so the results are the same bits.

use super::workspace::LayerWork;
use crate::config::MAX_LAYERS;
use crate::executor::{Executor, Job, Phase};
use crate::tables::Operators;
use crate::wavelet;
use core::ops::Range;

/// Most row blocks a unit is split into.
pub const MAX_ROW_BLOCKS: usize = 8;

/// Row blocks per unit for an executor of `threads` threads over `units` units: 1 (whole
/// units) unless the threads outnumber the units.
pub fn row_blocks(threads: usize, units: usize) -> usize {
    if units == 0 || threads <= units {
        1
    } else {
        threads.div_ceil(units).min(MAX_ROW_BLOCKS)
    }
}

/// `0 .. rows` in `blocks` consecutive ranges of `ceil(rows / blocks)` rows (the last shorter).
pub fn ranges(rows: usize, blocks: usize) -> impl Iterator<Item = Range<usize>> {
    let per = rows.div_ceil(blocks.max(1)).max(1);
    (0..rows).step_by(per).map(move |start| start..(start + per).min(rows))
}

/// Scratch of one row block of a finest-level pass (the padded rows of the row passes).
const fn pass_scratch(n: usize) -> usize {
    2 * n + 8
}

/// Whether layer `l`'s transform runs its finest level in `blocks` row blocks: it has a
/// level, and its interpolation scratch holds a pass scratch per block.
pub fn splits_wavelet(plan: &Operators, l: usize, work: &LayerWork, blocks: usize) -> bool {
    let cfg = plan.config();
    let n = cfg.layers[l].size as usize;
    blocks > 1 && cfg.levels_of(l) >= 1 && n >= 2 && work.interp.len() >= blocks * pass_scratch(n)
}

/// Splits `v` into consecutive parts of `r.len() * width` elements, one per range `r` of
/// [`ranges`]`(rows, blocks)`.
pub(crate) fn parts(
    mut v: &mut [f32],
    rows: usize,
    blocks: usize,
    width: usize,
) -> heapless::Vec<&mut [f32], MAX_ROW_BLOCKS> {
    let mut out = heapless::Vec::new();
    for r in ranges(rows, blocks) {
        let len = (r.len() * width).min(v.len());
        let (head, tail) = core::mem::take(&mut v).split_at_mut(len);
        if out.push(head).is_err() {
            break;
        }
        v = tail;
    }
    out
}

/// The jobs of one finest-level pass.
enum Pass<'b> {
    /// `W`'s column pass: grid -> the intermediate's low and high rows.
    ForwardColumns { grid: &'b [f32], low: &'b mut [f32], high: &'b mut [f32] },
    /// `W`'s row pass: intermediate -> grid rows.
    ForwardRows { block: &'b [f32], out: &'b mut [f32], tmp: &'b mut [f32] },
    /// `W^T`'s row pass: coefficients -> intermediate rows.
    InverseRows { data: &'b [f32], out: &'b mut [f32], tmp: &'b mut [f32] },
    /// `W^T`'s column pass: intermediate -> grid rows.
    InverseColumns { block: &'b [f32], out: &'b mut [f32] },
}

struct PassJob<'b> {
    wavelet: wavelet::Wavelet,
    n: usize,
    rows: Range<usize>,
    pass: Pass<'b>,
}

impl Job for PassJob<'_> {
    fn run(&mut self) {
        let (w, n, rows) = (self.wavelet, self.n, self.rows.clone());
        match &mut self.pass {
            Pass::ForwardColumns { grid, low, high } => wavelet::forward_finest_columns(w, n, grid, low, high, rows),
            Pass::ForwardRows { block, out, tmp } => wavelet::forward_finest_rows(w, n, block, out, tmp, rows),
            Pass::InverseRows { data, out, tmp } => wavelet::inverse_finest_rows(w, n, data, out, tmp, rows),
            Pass::InverseColumns { block, out } => wavelet::inverse_finest_columns(w, n, block, out, rows),
        }
    }
}

/// Which finest-level pass to run.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Which {
    ForwardColumns,
    ForwardRows,
    InverseRows,
    InverseColumns,
}

/// One phase: pass `which` of every layer in `split`, in row blocks: `W` on the layers'
/// accumulators with their grids (free in phase 3) as the level block, or `W^T` on the layer
/// grids with the accumulators (free in phase 1) as the level block.
fn pass_phase<E: Executor>(
    plan: &Operators,
    exec: &E,
    which: Which,
    layers: &mut [LayerWork],
    grids: &mut [&mut [f32]],
    split: &[bool; MAX_LAYERS],
    blocks: usize,
) {
    let cfg = plan.config();
    let wavelet = cfg.basis.wavelet;
    let mut jobs: Phase<PassJob, { MAX_LAYERS * MAX_ROW_BLOCKS }> = Phase::new();
    let forward = matches!(which, Which::ForwardColumns | Which::ForwardRows);
    for ((l, work), layer_grid) in layers.iter_mut().enumerate().zip(grids.iter_mut()) {
        let LayerWork { accumulator, interp, .. } = work;
        let (grid, block): (&mut [f32], &mut [f32]) =
            if forward { (accumulator, layer_grid) } else { (layer_grid, accumulator) };
        if !split[l] {
            continue;
        }
        let n = cfg.layers[l].size as usize;
        let (block, _) = block.split_at_mut((n * n).min(block.len()));
        let tmps = parts(interp, blocks, blocks, pass_scratch(n));
        match which {
            Which::ForwardColumns => {
                let grid: &[f32] = grid;
                let (low, high) = block.split_at_mut(n / 2 * n);
                let lows = parts(low, n / 2, blocks, n);
                let highs = parts(high, n / 2, blocks, n);
                for ((rows, low), high) in ranges(n / 2, blocks).zip(lows).zip(highs) {
                    jobs.push(PassJob { wavelet, n, rows, pass: Pass::ForwardColumns { grid, low, high } });
                }
            }
            Which::ForwardRows => {
                let block: &[f32] = block;
                for ((rows, out), tmp) in ranges(n, blocks).zip(parts(grid, n, blocks, n)).zip(tmps) {
                    jobs.push(PassJob { wavelet, n, rows, pass: Pass::ForwardRows { block, out, tmp } });
                }
            }
            Which::InverseRows => {
                let data: &[f32] = grid;
                for ((rows, out), tmp) in ranges(n, blocks).zip(parts(block, n, blocks, n)).zip(tmps) {
                    jobs.push(PassJob { wavelet, n, rows, pass: Pass::InverseRows { data, out, tmp } });
                }
            }
            Which::InverseColumns => {
                let block: &[f32] = block;
                for (rows, out) in ranges(n, blocks).zip(parts(grid, n, blocks, n)) {
                    jobs.push(PassJob { wavelet, n, rows, pass: Pass::InverseColumns { block, out } });
                }
            }
        }
    }
    jobs.run(exec);
}

/// `W`'s finest level of every layer in `split`, as two phases of row blocks (the column
/// pass, then the row pass) on the layers' accumulators; the coarser levels are left to
/// [`wavelet::forward_levels_split`] from level 1. Not inlined: its phases of up to `MAX_LAYERS *
/// MAX_ROW_BLOCKS` jobs are on the stack only when it runs.
#[inline(never)]
pub fn forward_finest<E: Executor>(
    plan: &Operators,
    exec: &E,
    layers: &mut [LayerWork],
    grids: &mut [&mut [f32]],
    split: &[bool; MAX_LAYERS],
    blocks: usize,
) {
    pass_phase(plan, exec, Which::ForwardColumns, layers, grids, split, blocks);
    pass_phase(plan, exec, Which::ForwardRows, layers, grids, split, blocks);
}

/// `W^T`'s finest level of every layer in `split` (after [`wavelet::inverse_levels_split`] down
/// to level 1), as two phases of row blocks (the row pass, then the column pass) on the layer
/// grids. Not inlined, like [`forward_finest`].
#[inline(never)]
pub fn inverse_finest<E: Executor>(
    plan: &Operators,
    exec: &E,
    layers: &mut [LayerWork],
    grids: &mut [&mut [f32]],
    split: &[bool; MAX_LAYERS],
    blocks: usize,
) {
    pass_phase(plan, exec, Which::InverseRows, layers, grids, split, blocks);
    pass_phase(plan, exec, Which::InverseColumns, layers, grids, split, blocks);
}
