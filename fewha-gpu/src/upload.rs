//! What goes to the device once: the plan's tables packed into one u32 and one f32 buffer, the
//! descriptor records the kernels read (pairs, units, layers, sensors; their word layouts are
//! declared once in [`crate::abi`], which also renders them for the WGSL), and the layout of
//! the one f32 work buffer that holds every vector of a step: the core's state at the core's
//! offsets ([`core_state`], the one reader of the core's `Layout`), then the step's own
//! vectors ([`WorkLayout`], one list), then the per-record scratch.
//!
//! This is bookkeeping only (offsets, copies and the per-source index ranges that turn the
//! core's scatters into gathers over the same terms in the same order); no arithmetic of the
//! step is done here.

use crate::abi::{self, fit_scalars, layer, mask, pair, pcg_scalars, unit, wfs};
use fewha_core::internals::operators::propagation::{Axis, Separable};
use fewha_core::internals::piston;
use fewha_core::internals::reduce::block_count;
use fewha_core::{Config, Layout, LoopMode, Plan};

/// The core's state vectors in the work buffer, at the core's own offsets (so that the state
/// the step reads and writes in place is read back as the core's `State`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CoreState {
    /// Length of the state.
    pub len: usize,
    /// The coefficients c, the residual r, the right-hand side b of the warm start.
    pub c: usize,
    pub r: usize,
    pub b: usize,
    /// The commands a^(0) and a^(-1).
    pub a0: usize,
    pub a1: usize,
    /// The least-squares fit's commands x (its warm start; `Mode::McaoFit`).
    pub fit_x: usize,
}

/// The core's state offsets: the one place this crate reads the core's [`Layout`].
pub fn core_state(layout: &Layout) -> CoreState {
    CoreState {
        len: layout.state_len(),
        c: layout.state.coefficients.start(),
        r: layout.state.residual.start(),
        b: layout.state.rhs.start(),
        a0: layout.state.commands.start(),
        a1: layout.state.previous_commands.start(),
        fit_x: layout.state.least_squares_commands.start(),
    }
}

/// Declares a struct of work-buffer offsets from one list of vectors: each field is a vector
/// whose length is the named field of the sizes struct, and `assign` takes their offsets one
/// after the other in the order written.
macro_rules! work_vectors {
    (
        $(#[$doc:meta])*
        pub struct $name:ident($sizes:ident) {
            $( $(#[$field_doc:meta])* $field:ident: $len:ident, )*
        }
    ) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default)]
        pub struct $name {
            $( $(#[$field_doc])* pub $field: usize, )*
        }

        impl $name {
            /// Takes every vector's offset, in declaration order.
            fn assign(sizes: &$sizes, take: &mut impl FnMut(usize) -> usize) -> Self {
                Self { $( $field: take(sizes.$len), )* }
            }
        }
    };
}

/// Blocks of the largest piston region: a layer's approximation block or a mirror's grid.
fn piston_blocks(cfg: &Config) -> usize {
    let layers = (0..cfg.layers.len()).map(|l| piston::layer_region(cfg, l).count());
    let mirrors = (0..cfg.dms.len()).map(|m| piston::mirror_region(cfg, m).count());
    layers.chain(mirrors).map(block_count).max().unwrap_or(0).max(1)
}

/// Lengths of the step's vectors.
struct StepSizes {
    coefficients: usize,
    slopes: usize,
    commands: usize,
    dot_blocks: usize,
    piston_blocks: usize,
    scalars: usize,
}

work_vectors! {
    /// Offsets (in f32 elements) of the step's own vectors in the work buffer, after the core's
    /// state.
    pub struct WorkLayout(StepSizes) {
        /// PCG: z = J^-1 r, M z, the direction p and q = M p.
        z: coefficients,
        mz: coefficients,
        p: coefficients,
        q: coefficients,
        /// Layer grids (W^T x), the layers' accumulators (sum_g P^T psi_g), wavelet scratch.
        grids: coefficients,
        acc: coefficients,
        wavelet: coefficients,
        /// The measured slopes of the step (all sensors).
        measured: slopes,
        /// The fitted commands a~ (command layout), then the new commands.
        fit: commands,
        /// Block partials of the two fused dot products: rho = (r, z) and mu = (M z, z).
        rho_partials: dot_blocks,
        mu_partials: dot_blocks,
        /// Block partials of one piston region (a layer's approximation block, a mirror).
        piston_partials: piston_blocks,
        /// The PCG scalars (`abi::pcg_scalars`).
        scalars: scalars,
    }
}

/// Lengths of the least-squares fit's vectors.
struct FitSizes {
    commands: usize,
    dot_blocks: usize,
    scalars: usize,
}

work_vectors! {
    /// Offsets of the least-squares fit's CG vectors in the work buffer.
    pub struct FitVectors(FitSizes) {
        /// The residual r, the direction p, q = A p, the right-hand side y.
        r: commands,
        p: commands,
        q: commands,
        y: commands,
        /// Block partials of the dot pair: the product read, and the pair's second output (the
        /// same product, unread).
        partials: dot_blocks,
        spare_partials: dot_blocks,
        /// The fit's scalars (`abi::fit_scalars`).
        scalars: scalars,
    }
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
    /// The fit's commands x, in the core's state.
    pub x: usize,
    /// The CG vectors.
    pub work: FitVectors,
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
    /// The core's state in the work buffer.
    pub state: CoreState,
    /// The step's own vectors in the work buffer.
    pub work: WorkLayout,
    /// Elements of the work buffer.
    pub work_len: usize,
    /// Offsets in `tu` of the lists the dispatches read (each a list of record offsets).
    pub lists: Lists,
    /// `tf` offsets of the prior D and of J^-1.
    pub prior: u32,
    pub inverse_preconditioner: u32,
    /// `tf` offset of the filters (lo at +0, hi at +`abi::FILTER_HI`) and their taps.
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

/// A unit record: `out` (side `side`) accumulating the `count` pairs listed at `pairs`.
fn unit_record(out: usize, side: usize, pairs: u32, count: usize) -> [u32; unit::WORDS] {
    let mut r = [0; unit::WORDS];
    r[unit::OUT] = at(out);
    r[unit::SIDE] = at(side);
    r[unit::PAIRS] = pairs;
    r[unit::COUNT] = at(count);
    r
}

/// A layer record: a grid of side `n` with `levels` wavelet levels at `offset` of its layout,
/// and the `count` pairs listed at `pairs`.
fn layer_record(n: u32, levels: u32, offset: usize, pairs: u32, count: usize) -> [u32; layer::WORDS] {
    let mut r = [0; layer::WORDS];
    r[layer::N] = n;
    r[layer::LEVELS] = levels;
    r[layer::OFF] = at(offset);
    r[layer::PAIRS] = pairs;
    r[layer::COUNT] = at(count);
    r
}

/// A mask-and-weight record: `buffer` (`points` values) times `weight` inside the mask at
/// `mask_at`.
fn mask_record(buffer: usize, weight: f32, points: usize, mask_at: u32) -> [u32; mask::WORDS] {
    let mut r = [0; mask::WORDS];
    r[mask::BUFFER] = at(buffer);
    r[mask::WEIGHT] = weight.to_bits();
    r[mask::POINTS] = at(points);
    r[mask::MASK] = mask_at;
    r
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
        let mut r = [0u32; pair::WORDS];
        [r[pair::XI], r[pair::XW0], r[pair::XW1]] = self.axis(&p.x);
        [r[pair::YI], r[pair::YW0], r[pair::YW1]] = self.axis(&p.y);
        r[pair::XR] = self.u(&touching(p.x.index, p.source_n));
        r[pair::YR] = self.u(&touching(p.y.index, p.source_n));
        r[pair::SRC] = at(src);
        r[pair::SRC_N] = at(p.source_n);
        r[pair::TMP] = at(tmp);
        r[pair::NX] = at(nx);
        [r[pair::ROW_LO], r[pair::ROW_HI]] = [rows.0, rows.1];
        r[pair::ADJ_IN] = at(adjoint_in);
        (self.u(&r), (rows.1 - rows.0) * nx as u32)
    }

    fn list(&mut self, records: &[u32]) -> List {
        List { at: self.u(records), len: records.len() as u32 }
    }
}

/// Packs `plan` for the device.
pub fn pack(plan: &Plan) -> Upload {
    let cfg: &Config = plan.config();
    let state = core_state(plan.layout());
    let coefficients = cfg.coefficient_len();
    let commands = cfg.command_len();
    let mut next = state.len;
    let mut take = |len: usize| {
        let at = next;
        next += len;
        at
    };
    let sizes = StepSizes {
        coefficients,
        slopes: cfg.slope_len(),
        commands,
        dot_blocks: block_count(coefficients),
        piston_blocks: piston_blocks(cfg),
        scalars: pcg_scalars::WORDS,
    };
    let work = WorkLayout::assign(&sizes, &mut take);

    let mut pk = Packer { tu: Vec::new(), tf: Vec::new() };
    let mut ext = Extents { coefficients: coefficients as u32, commands: commands as u32, ..Extents::default() };

    // Per-sensor buffers and records.
    let mut wfs_records = Vec::new();
    let mut sensor_bufs = Vec::new();
    for (g, sensor) in cfg.wfs.iter().enumerate() {
        let nodes = sensor.nodes();
        let ns = sensor.subapertures as usize;
        let m = ns * ns;
        let blocks = block_count(m);
        let (wave, slopes, adjoint, partials) =
            (take(nodes * nodes), take(2 * m), take(nodes * nodes), take(2 * blocks));
        sensor_bufs.push((wave, adjoint));
        let sh = plan.operators().shack_hartmann(g);
        let noise = plan.operators().noise(g);
        let mut r = [0u32; wfs::WORDS];
        let illum: Vec<u32> = sh.illuminated.iter().map(|&b| b as u32).collect();
        r[wfs::ILLUM] = pk.u(&illum);
        r[wfs::SCALE] = pk.f(sh.scale);
        let active: Vec<u32> = noise.active.iter().map(|&b| b as u32).collect();
        r[wfs::ACTIVE] = pk.u(&active);
        r[wfs::NOISE_BLOCKS] = if noise.blocks.is_empty() { abi::NONE } else { pk.f(noise.blocks) };
        ext.elongated |= !noise.blocks.is_empty();
        r[wfs::NS] = at(ns);
        r[wfs::K] = at(sh.k);
        r[wfs::NODES] = at(nodes);
        r[wfs::WAVE] = at(wave);
        r[wfs::SLOPES] = at(slopes);
        r[wfs::ADJ] = at(adjoint);
        r[wfs::COUNT] = noise.active_count;
        r[wfs::INV_VAR] = noise.inverse_variance.to_bits();
        // 0: sees tip-tilt; 1: blind (sigma^-2 Pi, or the exact MAP weight with blocks);
        // 2: blind with blocks, weighted Pi B Pi.
        r[wfs::TT] = match (noise.tip_tilt_blind, noise.projected && !noise.blocks.is_empty()) {
            (false, _) => 0,
            (true, false) => 1,
            (true, true) => 2,
        };
        r[wfs::MEASURED] = at(work.measured + cfg.slope_offset(g));
        r[wfs::PARTIALS] = at(partials);
        r[wfs::BLOCKS] = at(blocks);
        wfs_records.push(pk.u(&r));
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
    for (g, sensor) in cfg.wfs.iter().enumerate() {
        let nodes = sensor.nodes();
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
        wfs_units.push(pk.u(&unit_record(wave, nodes, list, own.len())));
        if cfg.control.loop_mode == LoopMode::Closed {
            let mut own = Vec::new();
            for (m, dm) in cfg.dms.iter().enumerate() {
                let p = plan.operators().mirror_propagation(g, m);
                let tmp = take(dm.actuators as usize * nodes);
                let (record, extent) = pk.pair(&p, state.a1 + cfg.command_offset(m), tmp, 0);
                ext.mirror_pair = ext.mirror_pair.max(extent);
                own.push(record);
                mirror_pairs.push(record);
            }
            let list = pk.u(&own);
            mirror_units.push(pk.u(&unit_record(wave, nodes, list, own.len())));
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
        dm_units.push(pk.u(&unit_record(work.fit + cfg.command_offset(m), na, list, own.len())));
        ext.actuators = ext.actuators.max(at(na * na));
    }

    let fit = pack_fit(plan, state, &mut pk, &mut take, work.grids);

    // Layers.
    let mut layer_records = Vec::new();
    for (l, grid) in cfg.layers.iter().enumerate() {
        let n = grid.size as usize;
        let pairs = pk.u(&layer_pairs[l]);
        let levels = cfg.levels_of(l);
        layer_records.push(pk.u(&layer_record(
            grid.size,
            levels,
            cfg.coefficient_offset(l),
            pairs,
            layer_pairs[l].len(),
        )));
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
    // The plan keeps alpha D and J^-1 per Mallat block; the shaders read one value per
    // coefficient, expanded here.
    let per_coefficient = |table: fewha_core::BlockConstants| {
        let mut values = vec![0.0f32; cfg.coefficient_len()];
        table.expand_into(&mut values);
        values
    };
    let prior = pk.f(&per_coefficient(plan.operators().prior()));
    let inverse_preconditioner = pk.f(&per_coefficient(plan.inverse_preconditioner()));
    let wavelet = cfg.basis.wavelet;
    let (taps, hi) = (wavelet.taps(), abi::FILTER_HI as usize);
    let mut filters = [0.0f32; abi::FILTER_WORDS as usize];
    filters[..taps].copy_from_slice(wavelet.dec_lo());
    filters[hi..hi + taps].copy_from_slice(wavelet.dec_hi());
    let filters = pk.f(&filters);
    let work_len = next.max(1);
    // Keep both tables non-empty (a zero-sized binding is invalid).
    pk.tu.push(0);
    pk.tf.push(0.0);
    Upload {
        fit,
        tu: pk.tu,
        tf: pk.tf,
        state,
        work,
        work_len,
        lists,
        prior,
        inverse_preconditioner,
        filters,
        taps: taps as u32,
        extents: ext,
    }
}

/// The least-squares fit's buffers and records (None unless `Mode::McaoFit`); `grids` is the
/// work offset of the layer grids.
fn pack_fit(
    plan: &Plan,
    state: CoreState,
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
    let sizes = FitSizes { commands, dot_blocks: block_count(commands), scalars: fit_scalars::WORDS };
    let mut f = LeastSquaresUpload {
        points: at(points),
        x: state.fit_x,
        work: FitVectors::assign(&sizes, take),
        iterations,
        ..LeastSquaresUpload::default()
    };
    let (mut layer_pairs, mut target_units, mut target_records, mut wave_records) = (vec![], vec![], vec![], vec![]);
    // Set 0: forward from x, transposed from the targets; set 1: from p, from the waves.
    let mut set_pairs = [Vec::new(), Vec::new()];
    let mut set_units = [Vec::new(), Vec::new()];
    let mut set_mirrors = [vec![Vec::new(); cfg.dms.len()], vec![Vec::new(); cfg.dms.len()]];
    for (t, &weight) in weights.iter().enumerate() {
        let (target, wave) = (take(points), take(points));
        target_records.push(pk.u(&mask_record(target, weight, points, mask)));
        wave_records.push(pk.u(&mask_record(wave, weight, points, mask)));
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
        target_units.push(pk.u(&unit_record(target, n_e, list, own.len())));
        let mut own_sets = [Vec::new(), Vec::new()];
        for (m, dm) in cfg.dms.iter().enumerate() {
            let tmp = take(dm.actuators as usize * n_e);
            let p = plan.operators().direction_mirror_propagation(t, m);
            for (k, (source, adjoint_in)) in [(f.x, target), (f.work.p, wave)].into_iter().enumerate() {
                let (record, extent) = pk.pair(&p, source + cfg.command_offset(m), tmp, adjoint_in);
                f.pair_extent = f.pair_extent.max(extent);
                own_sets[k].push(record);
                set_pairs[k].push(record);
                set_mirrors[k][m].push(record);
            }
        }
        for k in 0..2 {
            let list = pk.u(&own_sets[k]);
            set_units[k].push(pk.u(&unit_record(wave, n_e, list, own_sets[k].len())));
        }
    }
    let mut sets = [FitSet::default(); 2];
    for (k, set) in sets.iter_mut().enumerate() {
        let mut mirrors = Vec::new();
        for (m, dm) in cfg.dms.iter().enumerate() {
            let pairs = pk.u(&set_mirrors[k][m]);
            let count = set_mirrors[k][m].len();
            // Layer-record format (no levels): the DM's pairs over the directions.
            mirrors.push(pk.u(&layer_record(dm.actuators, 0, cfg.command_offset(m), pairs, count)));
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
