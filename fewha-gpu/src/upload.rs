//! What goes to the device once: the plan's tables packed into one u32 and one f32 buffer, the
//! descriptor records the kernels read (pairs, units, layers, sensors; their word layouts are
//! the constants at the top of `kernels.wgsl`), and the layout of the one f32 work buffer
//! that holds every vector of a step.
//!
//! This is bookkeeping only (offsets, copies and the per-source index ranges that turn the
//! core's scatters into gathers over the same terms in the same order); no arithmetic of the
//! step is done here.

use fewha_core::internals::operators::propagation::{Axis, Separable};
use fewha_core::internals::reduce::block_count;
use fewha_core::{Config, LoopMode, Plan};

/// Words of a pair record (`PR_*` in the kernels).
const PAIR_WORDS: usize = 16;
/// Words of a WFS record (`WR_*`).
const WFS_WORDS: usize = 16;

/// Offsets (in f32 elements) of the step's vectors in the work buffer.
#[derive(Clone, Debug, Default)]
pub struct WorkLayout {
    /// The state, in the core's layout: c, r, b, a^(0), a^(-1) at these offsets.
    pub state_len: usize,
    pub c: usize,
    pub r: usize,
    pub b: usize,
    pub a0: usize,
    pub a1: usize,
    /// PCG vectors.
    pub z: usize,
    pub mz: usize,
    pub p: usize,
    pub q: usize,
    /// Layer grids (W^T x), the layers' accumulators (sum_g P^T psi_g), wavelet scratch.
    pub grids: usize,
    pub acc: usize,
    pub wavelet: usize,
    /// The measured slopes of the step (all sensors).
    pub measured: usize,
    /// The fitted commands a~ (command layout), then the new commands.
    pub fit: usize,
    /// Partials of the two fused dot products.
    pub partials: [usize; 2],
    /// PCG scalars: rho_old, alpha_old, alpha, beta.
    pub scalars: usize,
    /// Total elements.
    pub len: usize,
}

/// One set of (direction, DM) pairs of the least-squares fit: their forward source, the
/// per-direction units accumulating them, and the per-DM records of the transposed pass.
#[derive(Clone, Copy, Debug, Default)]
pub struct FitSet {
    /// The (t, m) pair records.
    pub pairs: List,
    /// Per direction: the wave accumulating its mirrors (forward).
    pub units: List,
    /// Per DM: its pairs over the directions (transposed; layer-record format).
    pub mirrors: List,
}

/// The least-squares fit's records and work offsets (`Mode::McaoFit`).
#[derive(Clone, Copy, Debug, Default)]
pub struct LeastSquaresUpload {
    /// (t, l) pairs from the layer grids, and the per-direction target units.
    pub layer_pairs: List,
    pub target_units: List,
    /// Mask-and-weight records of the targets and of the waves.
    pub target_records: List,
    pub wave_records: List,
    /// Pairs from x (forward) whose transposed pass reads the targets.
    pub from_x: FitSet,
    /// Pairs from p (forward) whose transposed pass reads the waves.
    pub from_p: FitSet,
    /// Largest x-pass extents of the layer pairs and of the mirror pairs.
    pub layer_extent: u32,
    pub pair_extent: u32,
    /// Points of the pupil grid.
    pub points: u32,
    /// Work offsets: x (in the state), r, p, q, y, the dot partials and the scalars.
    pub x: usize,
    pub r: usize,
    pub p: usize,
    pub q: usize,
    pub y: usize,
    pub partials: [usize; 2],
    pub scalars: usize,
    /// CG iterations per step.
    pub iterations: u32,
}

/// The packed tables and records.
pub struct Upload {
    /// The least-squares fit, for `Mode::McaoFit`.
    pub fit: Option<LeastSquaresUpload>,
    /// u32 tables and records.
    pub tu: Vec<u32>,
    /// f32 tables.
    pub tf: Vec<f32>,
    /// Work buffer layout.
    pub work: WorkLayout,
    /// Offsets in `tu` of the lists the dispatches read (each a list of record offsets).
    pub lists: Lists,
    /// `tf` offsets of the prior D and of J^-1.
    pub prior: u32,
    pub inverse_preconditioner: u32,
    /// `tf` offset of the filters (lo at +0, hi at +8) and their taps.
    pub filters: u32,
    pub taps: u32,
    /// Largest element counts per kind of dispatch (workgroup counts).
    pub extents: Extents,
}

/// Offsets in `tu` of a list of record offsets, and its length.
#[derive(Clone, Copy, Debug, Default)]
pub struct List {
    pub at: u32,
    pub len: u32,
}

/// The record lists of a step.
#[derive(Clone, Copy, Debug, Default)]
pub struct Lists {
    /// (WFS, layer) pairs, and the WFS units accumulating them.
    pub layer_pairs: List,
    pub wfs_units: List,
    /// (WFS, DM) pairs (pseudo-open-loop slopes), and the WFS units accumulating them.
    pub mirror_pairs: List,
    pub mirror_units: List,
    /// (DM, layer) fitting pairs, and the DM units.
    pub fit_pairs: List,
    pub dm_units: List,
    /// Layers (with their (WFS, layer) pairs for P^T).
    pub layers: List,
    /// Sensors.
    pub wfs: List,
}

/// Largest element counts, for workgroup counts.
#[derive(Clone, Copy, Debug, Default)]
pub struct Extents {
    /// Largest `rows in use x target side` over each pair kind.
    pub layer_pair: u32,
    pub mirror_pair: u32,
    pub fit_pair: u32,
    /// Largest node grid, DM grid, layer grid.
    pub nodes: u32,
    pub actuators: u32,
    pub layer: u32,
    /// Largest subaperture count, and block count of a half.
    pub subapertures: u32,
    pub slope_blocks: u32,
    /// Coefficients, commands.
    pub coefficients: u32,
    pub commands: u32,
    /// Largest number of wavelet levels.
    pub levels: u32,
    /// Whether a sensor has an elongated spot (the noise weighting's second pass).
    pub elongated: bool,
}

fn at(v: usize) -> u32 {
    v as u32
}

/// For each source index `s < source_n`, the range of targets whose index is `s - 1` or `s`
/// (the targets that touch `s`, ascending; the index is non-decreasing).
fn touching(index: &[u32], source_n: usize) -> Vec<u32> {
    let mut out = Vec::with_capacity(2 * source_n);
    for s in 0..source_n as u32 {
        let start = index.partition_point(|&i| i + 1 < s);
        let end = index.partition_point(|&i| i <= s);
        out.extend([start as u32, end.max(start) as u32]);
    }
    out
}

struct Packer {
    tu: Vec<u32>,
    tf: Vec<f32>,
}

impl Packer {
    fn u(&mut self, v: &[u32]) -> u32 {
        let at = self.tu.len();
        self.tu.extend_from_slice(v);
        at as u32
    }

    fn f(&mut self, v: &[f32]) -> u32 {
        let at = self.tf.len();
        self.tf.extend_from_slice(v);
        at as u32
    }

    fn axis(&mut self, a: &Axis) -> [u32; 3] {
        [self.u(a.index), self.f(a.w0), self.f(a.w1)]
    }

    /// A pair record for `p` reading `src` (work offset), writing `tmp`; returns its offset
    /// and the x-pass extent (rows in use x target side).
    fn pair(&mut self, p: &Separable, src: usize, tmp: usize, adjoint_in: usize) -> (u32, u32) {
        let nx = p.x.len();
        let rows = match (p.y.index.first(), p.y.index.last()) {
            (Some(&a), Some(&b)) => (a, b + 2),
            _ => (0, 0),
        };
        let [xi, xw0, xw1] = self.axis(&p.x);
        let [yi, yw0, yw1] = self.axis(&p.y);
        let xr = self.u(&touching(p.x.index, p.source_n));
        let yr = self.u(&touching(p.y.index, p.source_n));
        let mut record = [0u32; PAIR_WORDS];
        record[..15].copy_from_slice(&[
            at(src),
            at(p.source_n),
            at(tmp),
            at(nx),
            xi,
            xw0,
            xw1,
            yi,
            yw0,
            yw1,
            rows.0,
            rows.1,
            xr,
            yr,
            at(adjoint_in),
        ]);
        (self.u(&record), (rows.1 - rows.0) * nx as u32)
    }

    fn list(&mut self, records: &[u32]) -> List {
        List { at: self.u(records), len: records.len() as u32 }
    }
}

/// Packs `plan` for the device.
pub fn pack(plan: &Plan) -> Upload {
    let cfg: &Config = plan.config();
    let layout = plan.layout();
    let coefficients = cfg.coefficient_len();
    let commands = cfg.command_len();
    let mut work = WorkLayout {
        state_len: layout.state_len(),
        c: layout.state.coefficients.start(),
        r: layout.state.residual.start(),
        b: layout.state.rhs.start(),
        a0: layout.state.commands.start(),
        a1: layout.state.previous_commands.start(),
        ..WorkLayout::default()
    };
    let mut next = layout.state_len();
    let mut take = |len: usize| {
        let at = next;
        next += len;
        at
    };
    work.z = take(coefficients);
    work.mz = take(coefficients);
    work.p = take(coefficients);
    work.q = take(coefficients);
    work.grids = take(coefficients);
    work.acc = take(coefficients);
    work.wavelet = take(coefficients);
    work.measured = take(cfg.slope_len());
    work.fit = take(commands);
    let dot_blocks = block_count(coefficients);
    work.partials = [take(dot_blocks), take(dot_blocks)];
    work.scalars = take(4);

    let mut pk = Packer { tu: Vec::new(), tf: Vec::new() };
    let mut ext = Extents { coefficients: coefficients as u32, commands: commands as u32, ..Extents::default() };

    // Per-sensor buffers and records.
    let mut wfs_records = Vec::new();
    let mut sensor_bufs = Vec::new();
    for (g, wfs) in cfg.wfs.iter().enumerate() {
        let nodes = wfs.nodes();
        let ns = wfs.subapertures as usize;
        let m = ns * ns;
        let blocks = block_count(m);
        let (wave, slopes, adjoint, partials) =
            (take(nodes * nodes), take(2 * m), take(nodes * nodes), take(2 * blocks));
        sensor_bufs.push((wave, adjoint));
        let sh = plan.operators().shack_hartmann(g);
        let illum: Vec<u32> = sh.illuminated.iter().map(|&b| b as u32).collect();
        let illum = pk.u(&illum);
        let scale = pk.f(sh.scale);
        let noise = plan.operators().noise(g);
        let active: Vec<u32> = noise.active.iter().map(|&b| b as u32).collect();
        let active = pk.u(&active);
        let blocks_at = if noise.blocks.is_empty() { u32::MAX } else { pk.f(noise.blocks) };
        ext.elongated |= !noise.blocks.is_empty();
        let record = [
            at(ns),
            at(sh.k),
            at(nodes),
            at(wave),
            at(slopes),
            at(adjoint),
            illum,
            scale,
            active,
            noise.active_count,
            noise.inverse_variance.to_bits(),
            noise.tip_tilt_blind as u32,
            at(work.measured + cfg.slope_offset(g)),
            at(partials),
            at(blocks),
            blocks_at,
        ];
        debug_assert_eq!(record.len(), WFS_WORDS);
        wfs_records.push(pk.u(&record));
        ext.nodes = ext.nodes.max(at(nodes * nodes));
        ext.subapertures = ext.subapertures.max(at(m));
        ext.slope_blocks = ext.slope_blocks.max(at(blocks));
    }

    // (WFS, layer) pairs: source the layer grid, input of P^T the WFS adjoint.
    let mut layer_pairs = vec![Vec::new(); cfg.layers.len()];
    let mut all_layer_pairs = Vec::new();
    let mut wfs_units = Vec::new();
    let mut mirror_pairs = Vec::new();
    let mut mirror_units = Vec::new();
    for (g, wfs) in cfg.wfs.iter().enumerate() {
        let nodes = wfs.nodes();
        let (wave, adjoint) = sensor_bufs[g];
        let mut own = Vec::new();
        for (l, layer) in cfg.layers.iter().enumerate() {
            let p = plan.operators().propagation(g, l);
            let tmp = take(layer.size as usize * nodes);
            let (record, extent) = pk.pair(&p, work.grids + cfg.coefficient_offset(l), tmp, adjoint);
            ext.layer_pair = ext.layer_pair.max(extent);
            own.push(record);
            layer_pairs[l].push(record);
            all_layer_pairs.push(record);
        }
        let list = pk.u(&own);
        wfs_units.push(pk.u(&[at(wave), at(nodes), list, own.len() as u32]));
        if cfg.control.loop_mode == LoopMode::Closed {
            let mut own = Vec::new();
            for (m, dm) in cfg.dms.iter().enumerate() {
                let p = plan.operators().mirror_propagation(g, m);
                let tmp = take(dm.actuators as usize * nodes);
                let (record, extent) = pk.pair(&p, work.a1 + cfg.command_offset(m), tmp, 0);
                ext.mirror_pair = ext.mirror_pair.max(extent);
                own.push(record);
                mirror_pairs.push(record);
            }
            let list = pk.u(&own);
            mirror_units.push(pk.u(&[at(wave), at(nodes), list, own.len() as u32]));
        }
    }

    // (DM, layer) fitting pairs into the fit buffer, in the command layout.
    let mut fit_pairs = Vec::new();
    let mut dm_units = Vec::new();
    for (m, dm) in cfg.dms.iter().enumerate() {
        let na = dm.actuators as usize;
        let mut own = Vec::new();
        for l in cfg.fit_layers(m) {
            let p = plan.operators().fitting(m, l);
            let tmp = take(cfg.layers[l].size as usize * na);
            let (record, extent) = pk.pair(&p, work.grids + cfg.coefficient_offset(l), tmp, 0);
            ext.fit_pair = ext.fit_pair.max(extent);
            own.push(record);
            fit_pairs.push(record);
        }
        let list = pk.u(&own);
        dm_units.push(pk.u(&[at(work.fit + cfg.command_offset(m)), at(na), list, own.len() as u32]));
        ext.actuators = ext.actuators.max(at(na * na));
    }

    let fit = pack_fit(plan, &mut pk, &mut take, work.grids);

    // Layers.
    let mut layer_records = Vec::new();
    for (l, layer) in cfg.layers.iter().enumerate() {
        let n = layer.size as usize;
        let pairs = pk.u(&layer_pairs[l]);
        let levels = cfg.levels_of(l);
        layer_records.push(pk.u(&[
            at(n),
            levels,
            at(cfg.coefficient_offset(l)),
            pairs,
            layer_pairs[l].len() as u32,
            0,
            0,
            0,
        ]));
        ext.layer = ext.layer.max(at(n * n));
        ext.levels = ext.levels.max(levels);
    }

    let lists = Lists {
        layer_pairs: pk.list(&all_layer_pairs),
        wfs_units: pk.list(&wfs_units),
        mirror_pairs: pk.list(&mirror_pairs),
        mirror_units: pk.list(&mirror_units),
        fit_pairs: pk.list(&fit_pairs),
        dm_units: pk.list(&dm_units),
        layers: pk.list(&layer_records),
        wfs: pk.list(&wfs_records),
    };
    let prior = pk.f(plan.operators().prior());
    let inverse_preconditioner = pk.f(plan.inverse_preconditioner());
    let wavelet = cfg.solver.wavelet;
    let mut filters = [0.0f32; 16];
    filters[..wavelet.taps()].copy_from_slice(wavelet.dec_lo());
    filters[8..8 + wavelet.taps()].copy_from_slice(wavelet.dec_hi());
    let filters = pk.f(&filters);
    work.len = next.max(1);
    // Keep both tables non-empty (a zero-sized binding is invalid).
    pk.tu.push(0);
    pk.tf.push(0.0);
    Upload {
        fit,
        tu: pk.tu,
        tf: pk.tf,
        work,
        lists,
        prior,
        inverse_preconditioner,
        filters,
        taps: wavelet.taps() as u32,
        extents: ext,
    }
}

/// The least-squares fit's buffers and records (None unless `Mode::McaoFit`); `grids` is the
/// work offset of the layer grids.
fn pack_fit(
    plan: &Plan,
    pk: &mut Packer,
    take: &mut impl FnMut(usize) -> usize,
    grids: usize,
) -> Option<LeastSquaresUpload> {
    let cfg = plan.config();
    let fewha_core::Mode::McaoFit { weights, iterations, .. } = cfg.mode else {
        return None;
    };
    let n_e = cfg.fit_grid_side();
    let points = n_e * n_e;
    let commands = cfg.command_len();
    let mask: Vec<u32> = plan.operators().pupil_mask().iter().map(|&b| b as u32).collect();
    let mask = pk.u(&mask);
    let mut f = LeastSquaresUpload {
        points: at(points),
        x: plan.layout().state.least_squares_commands.start(),
        iterations,
        ..LeastSquaresUpload::default()
    };
    f.r = take(commands);
    f.p = take(commands);
    f.q = take(commands);
    f.y = take(commands);
    let blocks = block_count(commands);
    f.partials = [take(blocks), take(blocks)];
    f.scalars = take(4);
    let (mut layer_pairs, mut target_units, mut target_records, mut wave_records) = (vec![], vec![], vec![], vec![]);
    // Set 0: forward from x, transposed from the targets; set 1: from p, from the waves.
    let mut set_pairs = [Vec::new(), Vec::new()];
    let mut set_units = [Vec::new(), Vec::new()];
    let mut set_mirrors = [vec![Vec::new(); cfg.dms.len()], vec![Vec::new(); cfg.dms.len()]];
    for (t, weight) in weights.iter().enumerate() {
        let (target, wave) = (take(points), take(points));
        target_records.push(pk.u(&[at(target), weight.to_bits(), at(points), mask]));
        wave_records.push(pk.u(&[at(wave), weight.to_bits(), at(points), mask]));
        let mut own = Vec::new();
        for (l, layer) in cfg.layers.iter().enumerate() {
            let tmp = take(layer.size as usize * n_e);
            let p = plan.operators().direction_layer_propagation(t, l);
            let (record, extent) = pk.pair(&p, grids + cfg.coefficient_offset(l), tmp, 0);
            f.layer_extent = f.layer_extent.max(extent);
            own.push(record);
            layer_pairs.push(record);
        }
        let list = pk.u(&own);
        target_units.push(pk.u(&[at(target), at(n_e), list, own.len() as u32]));
        let mut own_sets = [Vec::new(), Vec::new()];
        for (m, dm) in cfg.dms.iter().enumerate() {
            let tmp = take(dm.actuators as usize * n_e);
            let p = plan.operators().direction_mirror_propagation(t, m);
            for (k, (source, adjoint_in)) in [(f.x, target), (f.p, wave)].into_iter().enumerate() {
                let (record, extent) = pk.pair(&p, source + cfg.command_offset(m), tmp, adjoint_in);
                f.pair_extent = f.pair_extent.max(extent);
                own_sets[k].push(record);
                set_pairs[k].push(record);
                set_mirrors[k][m].push(record);
            }
        }
        for k in 0..2 {
            let list = pk.u(&own_sets[k]);
            set_units[k].push(pk.u(&[at(wave), at(n_e), list, own_sets[k].len() as u32]));
        }
    }
    let mut sets = [FitSet::default(); 2];
    for (k, set) in sets.iter_mut().enumerate() {
        let mut mirrors = Vec::new();
        for (m, dm) in cfg.dms.iter().enumerate() {
            let pairs = pk.u(&set_mirrors[k][m]);
            let count = set_mirrors[k][m].len() as u32;
            mirrors.push(pk.u(&[dm.actuators, 0, at(cfg.command_offset(m)), pairs, count, 0, 0, 0]));
        }
        *set = FitSet { pairs: pk.list(&set_pairs[k]), units: pk.list(&set_units[k]), mirrors: pk.list(&mirrors) };
    }
    [f.from_x, f.from_p] = sets;
    f.layer_pairs = pk.list(&layer_pairs);
    f.target_units = pk.list(&target_units);
    f.target_records = pk.list(&target_records);
    f.wave_records = pk.list(&wave_records);
    Some(f)
}

#[cfg(test)]
mod tests {
    #[test]
    fn touching_ranges_cover_the_targets_of_each_source() {
        // Targets 0..6 with source indices 0 0 1 2 2 4 (non-decreasing).
        let index = [0u32, 0, 1, 2, 2, 4];
        let r = super::touching(&index, 6);
        let range = |s: usize| (r[2 * s] as usize, r[2 * s + 1] as usize);
        for s in 0..6u32 {
            let (a, b) = range(s as usize);
            let expected: Vec<usize> = (0..index.len()).filter(|&j| index[j] == s || index[j] + 1 == s).collect();
            assert_eq!((a..b).collect::<Vec<_>>(), expected, "source {s}");
        }
    }
}
