//! What goes to the device once: the plan's tables packed into one u32 and one f32 buffer, the
//! descriptor records the kernels read (pairs, units, layers, sensors; their word layouts are
//! declared once in [`crate::abi`], which also renders them for the WGSL, [`records`]), and
//! the layout of the one f32 work buffer that holds every vector of a step ([`work`]: the
//! core's state and PCG vectors at the core's offsets, then the step's own vectors, then the
//! per-record scratch). [`pack`] packs a plan; [`fit`] the least-squares fit's part.
//!
//! This is bookkeeping only (offsets, copies and the per-source index ranges that turn the
//! core's scatters into gathers over the same terms in the same order); no arithmetic of the
//! step is done here.

pub mod fit;
mod records;
pub mod work;

pub use fit::{FitSet, LeastSquaresUpload};
pub use work::{core_state, CoreState, FitVectors, InWork, StepVectors};

use crate::abi::{self, wfs};
use fewha_core::internals::reduce::block_count;
use fewha_core::layout::scratch::{GridRegions, PcgRegions};
use fewha_core::{BlockConstants, LoopMode, Plan};
use records::{at, filter_block, layer_record, unit_record, Tables};
use work::{StepSizes, Work};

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
    /// The core's PCG vectors and layer grids in the work buffer (the core's declarations).
    pub pcg: InWork<PcgRegions>,
    pub grids: InWork<GridRegions>,
    /// The step's own vectors in the work buffer.
    pub work: StepVectors,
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

/// Packs `plan` for the device.
pub fn pack(plan: &Plan) -> Upload {
    let cfg = plan.config();
    let state = core_state(plan.layout());
    let mut work = Work::after(&state);
    let (pcg, grids) = work::core_scratch(plan.layout(), &mut work);
    let own = StepVectors::assign(&StepSizes::of(cfg), &mut work);
    let extents =
        Extents { coefficients: at(cfg.coefficient_len()), commands: at(cfg.command_len()), ..Extents::default() };
    let mut p = Packing { plan, tables: Tables { tu: Vec::new(), tf: Vec::new() }, work, extents };
    let grids_at = grids.at(|r| r.layer_grids);

    let (wfs_records, sensor_buffers) = p.sensors(own.measured);
    let mut pairs = SensorPairs { per_layer: vec![Vec::new(); cfg.layers.len()], ..SensorPairs::default() };
    for (g, &buffers) in sensor_buffers.iter().enumerate() {
        p.sensor_pairs(g, buffers, grids_at, state.a1, &mut pairs);
    }
    let (fit_pairs, dm_units) = p.fitting_pairs(grids_at, own.fit);
    let fit = fit::pack_fit(plan, state, &mut p.tables, &mut p.work, grids_at);
    let layer_records = p.layers(&pairs.per_layer);

    let t = &mut p.tables;
    let lists = Lists {
        layer_pairs: t.list(&pairs.layer),
        wfs_units: t.list(&pairs.wfs_units),
        mirror_pairs: t.list(&pairs.mirror),
        mirror_units: t.list(&pairs.mirror_units),
        fit_pairs: t.list(&fit_pairs),
        dm_units: t.list(&dm_units),
        layers: t.list(&layer_records),
        wfs: t.list(&wfs_records),
    };
    let prior = p.per_coefficient(plan.operators().prior());
    let inverse_preconditioner = p.per_coefficient(plan.inverse_preconditioner());
    let filters = p.tables.f(&filter_block(cfg.basis.wavelet));
    let work_len = p.work.len();
    // Keep both tables non-empty (a zero-sized binding is invalid).
    p.tables.tu.push(0);
    p.tables.tf.push(0.0);
    Upload {
        fit,
        tu: p.tables.tu,
        tf: p.tables.tf,
        state,
        pcg,
        grids,
        work: own,
        work_len,
        lists,
        prior,
        inverse_preconditioner,
        filters,
        taps: at(cfg.basis.wavelet.taps()),
        extents: p.extents,
    }
}

/// A plan being packed: the tables and the work buffer it appends to, the extents so far.
struct Packing<'a> {
    plan: &'a Plan<'a>,
    tables: Tables,
    work: Work,
    extents: Extents,
}

/// A sensor's work buffers that its pairs' units read: the wavefront (forward) and the
/// adjoint Gamma^T output (the transposed pass's input).
#[derive(Clone, Copy)]
struct SensorBuffers {
    wave: usize,
    adjoint: usize,
}

/// The pair and unit records of the sensors.
#[derive(Default)]
struct SensorPairs {
    /// (WFS, layer) pairs: per layer (for its P^T), and all of them in sensor order.
    per_layer: Vec<Vec<u32>>,
    layer: Vec<u32>,
    /// Per sensor, the unit accumulating its layer pairs.
    wfs_units: Vec<u32>,
    /// (WFS, DM) pairs (closed loop), and per sensor the unit accumulating them.
    mirror: Vec<u32>,
    mirror_units: Vec<u32>,
}

impl Packing<'_> {
    /// Every sensor's buffers and record; `measured` is the work offset of the measured
    /// slopes (all sensors).
    fn sensors(&mut self, measured: usize) -> (Vec<u32>, Vec<SensorBuffers>) {
        let cfg = self.plan.config();
        let (mut records, mut buffers) = (Vec::new(), Vec::new());
        for g in 0..cfg.wfs.len() {
            let (record, sensor_buffers) = self.sensor(g, measured + cfg.slope_offset(g));
            records.push(record);
            buffers.push(sensor_buffers);
        }
        (records, buffers)
    }

    /// Sensor `g`'s buffers (wavefront, slopes, adjoint, tip-tilt partials), its tables and
    /// its record, which reads its measured slopes at `measured`.
    fn sensor(&mut self, g: usize, measured: usize) -> (u32, SensorBuffers) {
        let sensor = &self.plan.config().wfs[g];
        let (nodes, ns) = (sensor.nodes(), sensor.subapertures as usize);
        let m = ns * ns;
        let blocks = block_count(m);
        let w = &mut self.work;
        let (wave, slopes, adjoint, partials) =
            (w.take(nodes * nodes), w.take(2 * m), w.take(nodes * nodes), w.take(2 * blocks));
        let (sh, noise) = (self.plan.operators().shack_hartmann(g), self.plan.operators().noise(g));
        let t = &mut self.tables;
        let mut r = [0u32; wfs::WORDS];
        r[wfs::ILLUM] = t.u(&sh.illuminated.iter().map(|&b| b as u32).collect::<Vec<_>>());
        r[wfs::SCALE] = t.f(sh.scale);
        r[wfs::ACTIVE] = t.u(&noise.active.iter().map(|&b| b as u32).collect::<Vec<_>>());
        r[wfs::NOISE_BLOCKS] = if noise.blocks.is_empty() { abi::NONE } else { t.f(noise.blocks) };
        [r[wfs::NS], r[wfs::K], r[wfs::NODES]] = [at(ns), at(sh.k), at(nodes)];
        [r[wfs::WAVE], r[wfs::SLOPES], r[wfs::ADJ]] = [at(wave), at(slopes), at(adjoint)];
        r[wfs::COUNT] = noise.active_count;
        r[wfs::INV_VAR] = noise.inverse_variance.to_bits();
        // 0: sees tip-tilt; 1: blind (sigma^-2 Pi, or the exact MAP weight with blocks);
        // 2: blind with blocks, weighted Pi B Pi.
        r[wfs::TT] = match (noise.tip_tilt_blind, noise.projected && !noise.blocks.is_empty()) {
            (false, _) => 0,
            (true, false) => 1,
            (true, true) => 2,
        };
        [r[wfs::MEASURED], r[wfs::PARTIALS], r[wfs::BLOCKS]] = [at(measured), at(partials), at(blocks)];
        let e = &mut self.extents;
        e.elongated |= !noise.blocks.is_empty();
        e.nodes = e.nodes.max(at(nodes * nodes));
        e.subapertures = e.subapertures.max(at(m));
        e.slope_blocks = e.slope_blocks.max(at(blocks));
        (t.u(&r), SensorBuffers { wave, adjoint })
    }

    /// Sensor `g`'s pairs: from every layer grid (at `grids` + the layer's offset; P^T reads
    /// the sensor's adjoint) and, in closed loop, from every mirror's a^(-1) (at `a1` + the
    /// mirror's offset), each kind with the unit accumulating it into the sensor's wavefront.
    fn sensor_pairs(&mut self, g: usize, buffers: SensorBuffers, grids: usize, a1: usize, out: &mut SensorPairs) {
        let cfg = self.plan.config();
        let nodes = cfg.wfs[g].nodes();
        let mut own = Vec::new();
        for (l, layer) in cfg.layers.iter().enumerate() {
            let p = self.plan.operators().propagation(g, l);
            let tmp = self.work.take(layer.size as usize * nodes);
            let (record, extent) = self.tables.pair(&p, grids + cfg.coefficient_offset(l), tmp, buffers.adjoint);
            self.extents.layer_pair = self.extents.layer_pair.max(extent);
            own.push(record);
            out.per_layer[l].push(record);
            out.layer.push(record);
        }
        out.wfs_units.push(self.unit(buffers.wave, nodes, &own));
        if cfg.control.loop_mode == LoopMode::Closed {
            let mut own = Vec::new();
            for (m, dm) in cfg.dms.iter().enumerate() {
                let p = self.plan.operators().mirror_propagation(g, m);
                let tmp = self.work.take(dm.actuators as usize * nodes);
                let (record, extent) = self.tables.pair(&p, a1 + cfg.command_offset(m), tmp, 0);
                self.extents.mirror_pair = self.extents.mirror_pair.max(extent);
                own.push(record);
                out.mirror.push(record);
            }
            out.mirror_units.push(self.unit(buffers.wave, nodes, &own));
        }
    }

    /// A unit record: `out` (side `side`) accumulating the pair records `pairs`.
    fn unit(&mut self, out: usize, side: usize, pairs: &[u32]) -> u32 {
        let list = self.tables.u(pairs);
        self.tables.u(&unit_record(out, side, list, pairs.len()))
    }

    /// The (DM, layer) fitting pairs from the layer grids (at `grids`) and the DM units
    /// accumulating them into the fitted commands (at `fit`, in the command layout).
    fn fitting_pairs(&mut self, grids: usize, fit: usize) -> (Vec<u32>, Vec<u32>) {
        let cfg = self.plan.config();
        let (mut pairs, mut units) = (Vec::new(), Vec::new());
        for (m, dm) in cfg.dms.iter().enumerate() {
            let na = dm.actuators as usize;
            let mut own = Vec::new();
            for l in cfg.fit_layers(m) {
                let p = self.plan.operators().fitting(m, l);
                let tmp = self.work.take(cfg.layers[l].size as usize * na);
                let (record, extent) = self.tables.pair(&p, grids + cfg.coefficient_offset(l), tmp, 0);
                self.extents.fit_pair = self.extents.fit_pair.max(extent);
                own.push(record);
                pairs.push(record);
            }
            units.push(self.unit(fit + cfg.command_offset(m), na, &own));
            self.extents.actuators = self.extents.actuators.max(at(na * na));
        }
        (pairs, units)
    }

    /// The layer records, each with its (WFS, layer) pairs `per_layer[l]` (for P^T).
    fn layers(&mut self, per_layer: &[Vec<u32>]) -> Vec<u32> {
        let cfg = self.plan.config();
        let mut records = Vec::new();
        for ((l, grid), pairs) in cfg.layers.iter().enumerate().zip(per_layer) {
            let n = grid.size as usize;
            let list = self.tables.u(pairs);
            let levels = cfg.levels_of(l);
            let record = layer_record(grid.size, levels, cfg.coefficient_offset(l), list, pairs.len());
            records.push(self.tables.u(&record));
            self.extents.layer = self.extents.layer.max(at(n * n));
            self.extents.levels = self.extents.levels.max(levels);
        }
        records
    }

    /// A per-block table of the plan (alpha D, J^-1) expanded to one value per coefficient,
    /// as the shaders read it; its `tf` offset.
    fn per_coefficient(&mut self, table: BlockConstants) -> u32 {
        let mut values = vec![0.0f32; self.plan.config().coefficient_len()];
        table.expand_into(&mut values);
        self.tables.f(&values)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::expect_used)] // a test reports a failure by panicking

    use fewha_core::internals::reduce::block_count;
    use fewha_core::{reference, Layout, Plan, PlanStorage};

    #[test]
    fn the_pcg_vectors_keep_the_cores_layout_between_the_state_and_the_own_vectors() {
        let cfg = reference::CONFIG;
        let layout = Layout::new(&cfg).expect("layout");
        let (mut f, mut u, mut b) =
            (vec![0.0; layout.plan_f32_len()], vec![0; layout.plan_u32_len()], vec![0; layout.plan_u8_len()]);
        let mut scratch = vec![0.0; layout.scratch_len()];
        let storage = PlanStorage { f32s: &mut f, u32s: &mut u, u8s: &mut b };
        let plan = Plan::new(cfg, storage, &mut scratch).expect("plan");
        let up = super::pack(&plan);
        let (pcg, grids) = (layout.scratch.pcg, layout.scratch.grids);
        let z = up.pcg.at(|r| r.z);
        let placed = pcg.regions().into_iter().map(|r| (r, up.pcg.at(|_| r)));
        let placed = placed.chain(grids.regions().into_iter().map(|r| (r, up.grids.at(|_| r))));
        for (region, at) in placed {
            assert_eq!(at - z, region.start() - pcg.z.start(), "{region:?}: the core's relative offset");
            assert!(at >= up.state.len && at + region.count() <= up.work.acc, "{region:?} at {at}");
        }
        let (rho, mu) = up.pcg.dot_halves();
        assert_eq!((rho, mu - rho), (up.pcg.at(|r| r.dot_partials), block_count(cfg.coefficient_len())));
        assert!(up.work.scalars < up.work_len);
    }
}
