//! The least-squares fit's upload (`Mode::McaoFit`): its CG vectors, the per-direction target
//! and wave buffers with their mask-and-weight records, and the pair records of the forward
//! and the transposed passes, in the order of the core's `solver::least_squares`.

use super::records::{at, layer_record, mask_record, unit_record, Tables};
use super::work::{CoreState, FitSizes, FitVectors, Work};
use super::List;
use fewha_core::{Mode, Plan};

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

/// The record offsets of the fit, gathered direction by direction. The two sets: 0 forward
/// from x, transposed from the targets; 1 forward from p, transposed from the waves.
struct FitRecords {
    layer_pairs: Vec<u32>,
    target_units: Vec<u32>,
    target_records: Vec<u32>,
    wave_records: Vec<u32>,
    /// Per set: the (t, m) pairs, the per-direction units, per DM its pairs.
    set_pairs: [Vec<u32>; 2],
    set_units: [Vec<u32>; 2],
    set_mirrors: [Vec<Vec<u32>>; 2],
}

/// What packing one direction reads: the plan, the tables and work buffer it appends to, the
/// work offset of the layer grids, the `tu` offset of the pupil mask.
struct FitPacker<'a> {
    plan: &'a Plan<'a>,
    tables: &'a mut Tables,
    work: &'a mut Work,
    grids: usize,
    mask: u32,
}

/// The least-squares fit's buffers and records (None unless `Mode::McaoFit`); `grids` is the
/// work offset of the layer grids.
pub(super) fn pack_fit(
    plan: &Plan,
    state: CoreState,
    tables: &mut Tables,
    work: &mut Work,
    grids: usize,
) -> Option<LeastSquaresUpload> {
    let cfg = plan.config();
    let Mode::McaoFit { weights, iterations, .. } = cfg.mode else {
        return None;
    };
    let n_e = cfg.fit_grid_side();
    let mask: Vec<u32> = plan.operators().pupil_mask().iter().map(|&b| b as u32).collect();
    let mask = tables.u(&mask);
    let mut f = LeastSquaresUpload {
        points: at(n_e * n_e),
        x: state.fit_x,
        work: FitVectors::assign(&FitSizes::of(cfg), work),
        iterations,
        ..LeastSquaresUpload::default()
    };
    let dms = cfg.dms.len();
    let mut records = FitRecords {
        layer_pairs: Vec::new(),
        target_units: Vec::new(),
        target_records: Vec::new(),
        wave_records: Vec::new(),
        set_pairs: [Vec::new(), Vec::new()],
        set_units: [Vec::new(), Vec::new()],
        set_mirrors: [vec![Vec::new(); dms], vec![Vec::new(); dms]],
    };
    let mut packer = FitPacker { plan, tables, work, grids, mask };
    for (t, &weight) in weights.iter().enumerate() {
        packer.direction(t, weight, &mut f, &mut records);
    }
    [f.from_x, f.from_p] = packer.sets(&records);
    let tables = packer.tables;
    f.layer_pairs = tables.list(&records.layer_pairs);
    f.target_units = tables.list(&records.target_units);
    f.target_records = tables.list(&records.target_records);
    f.wave_records = tables.list(&records.wave_records);
    Some(f)
}

impl FitPacker<'_> {
    /// Direction `t` (weight `weight`): its target and wave, their mask-and-weight records,
    /// the target unit over the layers and the waves' units over the mirrors, both sets.
    fn direction(&mut self, t: usize, weight: f32, f: &mut LeastSquaresUpload, records: &mut FitRecords) {
        let cfg = self.plan.config();
        let n_e = cfg.fit_grid_side();
        let points = n_e * n_e;
        let (target, wave) = (self.work.take(points), self.work.take(points));
        records.target_records.push(self.tables.u(&mask_record(target, weight, points, self.mask)));
        records.wave_records.push(self.tables.u(&mask_record(wave, weight, points, self.mask)));
        let mut own = Vec::new();
        for (l, layer) in cfg.layers.iter().enumerate() {
            let tmp = self.work.take(layer.size as usize * n_e);
            let p = self.plan.operators().direction_layer_propagation(t, l);
            let (record, extent) = self.tables.pair(&p, self.grids + cfg.coefficient_offset(l), tmp, 0);
            f.layer_extent = f.layer_extent.max(extent);
            own.push(record);
            records.layer_pairs.push(record);
        }
        let list = self.tables.u(&own);
        records.target_units.push(self.tables.u(&unit_record(target, n_e, list, own.len())));
        let own_sets = self.direction_mirrors(t, [(f.x, target), (f.work.p, wave)], f, records);
        for (k, own) in own_sets.iter().enumerate() {
            let list = self.tables.u(own);
            records.set_units[k].push(self.tables.u(&unit_record(wave, n_e, list, own.len())));
        }
    }

    /// Direction `t`'s (t, m) pairs of both sets, set `k` reading `sources[k].0` forward and
    /// `sources[k].1` transposed; returns each set's pairs of this direction.
    fn direction_mirrors(
        &mut self,
        t: usize,
        sources: [(usize, usize); 2],
        f: &mut LeastSquaresUpload,
        records: &mut FitRecords,
    ) -> [Vec<u32>; 2] {
        let cfg = self.plan.config();
        let n_e = cfg.fit_grid_side();
        let mut own_sets = [Vec::new(), Vec::new()];
        for (m, dm) in cfg.dms.iter().enumerate() {
            let tmp = self.work.take(dm.actuators as usize * n_e);
            let p = self.plan.operators().direction_mirror_propagation(t, m);
            for (k, (source, adjoint_in)) in sources.into_iter().enumerate() {
                let (record, extent) = self.tables.pair(&p, source + cfg.command_offset(m), tmp, adjoint_in);
                f.pair_extent = f.pair_extent.max(extent);
                own_sets[k].push(record);
                records.set_pairs[k].push(record);
                records.set_mirrors[k][m].push(record);
            }
        }
        own_sets
    }

    /// The two sets' lists, with per DM a layer-format record (no levels) of its pairs over
    /// the directions.
    fn sets(&mut self, records: &FitRecords) -> [FitSet; 2] {
        let cfg = self.plan.config();
        let mut sets = [FitSet::default(); 2];
        for (k, set) in sets.iter_mut().enumerate() {
            let mut mirrors = Vec::new();
            for (m, dm) in cfg.dms.iter().enumerate() {
                let pairs = self.tables.u(&records.set_mirrors[k][m]);
                let count = records.set_mirrors[k][m].len();
                mirrors.push(self.tables.u(&layer_record(dm.actuators, 0, cfg.command_offset(m), pairs, count)));
            }
            let (pairs, units) = (self.tables.list(&records.set_pairs[k]), self.tables.list(&records.set_units[k]));
            *set = FitSet { pairs, units, mirrors: self.tables.list(&mirrors) };
        }
        sets
    }
}
