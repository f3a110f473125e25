//! [`Operators`]: the validated configuration, its layout, the masks, the interpolation
//! tables and the prior, everything the system operator M and the right-hand side need. The
//! preconditioner J is measured on these by [`crate::plan`] and kept next to them in the
//! [`crate::Plan`]; the solver takes the tables and J as two arguments.

use super::interpolation::{self, AxisGeometry, Edge, SourceGrid};
use super::BlockConstants;
use super::{elongation, pupil};
use crate::arena::{region, Carver};
use crate::config::{Config, MAX_WFS};
use crate::error::{Error, Field, Grid, Target};
use crate::layout::Layout;
use crate::operators::noise::NoiseWeighting;
use crate::operators::prior;
use crate::operators::propagation::Separable;
use crate::operators::shack_hartmann::ShackHartmann;
use crate::wavelet;

/// The error for a footprint of `target` that leaves `source`.
fn outside(source: Grid, target: Target) -> impl Fn(interpolation::OutsideGrid) -> Error {
    move |e| Error::FootprintOutsideGrid { source, target, extent: e.extent as f32, limit: e.limit as f32 }
}

/// Builds the tables from every layer and every mirror to one target grid (a sensor's nodes,
/// a fit direction's pupil points) with `build(offset, axes, edge)`: `geometry(height,
/// source)` is the target's pair of axes seen at that height on that source grid, `offsets`
/// the tables' offsets of layer l and of mirror m. A layer must hold the target's footprint
/// (the error names both); mirrors are finite: beyond their influence they correct nothing.
fn from_layers_and_mirrors(
    config: &Config,
    target: Target,
    geometry: impl Fn(f64, SourceGrid) -> [AxisGeometry; 2],
    offsets: (impl Fn(usize) -> usize, impl Fn(usize) -> usize),
    build: &mut impl FnMut(usize, [AxisGeometry; 2], Edge) -> Result<(), interpolation::OutsideGrid>,
) -> Result<(), Error> {
    let (layer_offset, dm_offset) = offsets;
    for (l, layer) in config.layers.iter().enumerate() {
        let axes = geometry(layer.height as f64, SourceGrid::layer(layer));
        build(layer_offset(l), axes, Edge::Inside).map_err(outside(Grid::Layer(l), target))?;
    }
    for (m, dm) in config.dms.iter().enumerate() {
        let axes = geometry(dm.height as f64, SourceGrid::centred(dm.actuators as usize, dm.pitch as f64));
        let _outside_is_zero = build(dm_offset(m), axes, Edge::ZeroOutside);
    }
    Ok(())
}

/// The immutable operator tables of a validated configuration.
#[derive(Clone, Copy, Debug)]
pub struct Operators<'a> {
    config: Config<'a>,
    layout: Layout,
    alpha: f32,
    active_count: [u32; MAX_WFS],
    /// The plan f32 arena up to J^-1: interpolation weights, WFS tables, alpha D.
    tables: &'a [f32],
    indices: &'a [u32],
    masks: &'a [u8],
}

impl<'a> Operators<'a> {
    /// Builds the tables of a validated `config` with layout `layout` into `tables` (the plan
    /// f32 arena up to J^-1), `indices` and `masks`, whose lengths the caller checked.
    pub(crate) fn build(
        config: Config<'a>,
        layout: Layout,
        tables: &'a mut [f32],
        indices: &'a mut [u32],
        masks: &'a mut [u8],
    ) -> Result<Self, Error> {
        let active_count = Self::illuminate(&config, &layout, tables, masks);
        if let Some(g) = (0..config.wfs.len()).find(|&g| active_count[g] == 0) {
            return Err(Error::invalid(
                Field::at("wfs", g, "subapertures"),
                "no subaperture is active (the pupil leaves each below the illumination threshold)",
            ));
        }
        Self::build_tables(&config, &layout, tables, indices)?;
        Self::fill_pupil_mask(&config, &layout, masks);

        let alpha = config.alpha();
        // alpha and every alpha D must be normal positive f32 values.
        let normal = |v: f64| v.is_finite() && v >= f32::MIN_POSITIVE as f64 && v < f32::MAX as f64;
        if !normal(alpha) {
            return Err(Error::invalid(
                Field::of("solver", "regularization"),
                "the resulting alpha is not a positive finite (normal) f32",
            ));
        }
        if !Self::fill_prior(&config, &layout, alpha, tables) {
            return Err(Error::invalid(
                Field::of("layers", "cn2_fraction"),
                "alpha D overflows or underflows f32 for these fractions and this alpha",
            ));
        }
        Ok(Operators { config, layout, alpha: alpha as f32, active_count, tables, indices, masks })
    }

    fn illuminate(config: &Config, layout: &Layout, tables: &mut [f32], masks: &mut [u8]) -> [u32; MAX_WFS] {
        let mut active_count = [0; MAX_WFS];
        let mut f = Carver::new(tables);
        let mut b = Carver::new(masks);
        for (g, wfs) in config.wfs.iter().enumerate() {
            let own = layout.plan.wfs_tables[g].carve(&mut f);
            let mask = layout.plan.wfs_masks[g].carve(&mut b);
            let given = config.subaperture_masks.map(|m| config.subaperture_mask_of(m, g));
            active_count[g] =
                pupil::illuminate(&config.telescope, wfs, given, mask.illuminated, mask.active, own.subaperture_scale);
            match config.noise_covariances {
                Some(c) => elongation::given_inverse_covariance(
                    config.noise_covariance_of(c, g),
                    mask.active,
                    own.noise_blocks,
                ),
                None => elongation::inverse_covariance(&config.telescope, wfs, mask.active, own.noise_blocks),
            }
        }
        active_count
    }

    fn build_tables(config: &Config, layout: &Layout, tables: &mut [f32], indices: &mut [u32]) -> Result<(), Error> {
        let axes = &layout.plan.axes;
        let weights = layout.plan.weights.carve(&mut Carver::new(tables));
        let (w0, w1) = (weights.interpolation_weight_lower, weights.interpolation_weight_upper);
        let mut build = |offset: usize, geometry: [AxisGeometry; 2], edge: Edge| {
            let n = geometry[0].target_n;
            let mut result = Ok(());
            for (a, g) in geometry.iter().enumerate() {
                let o = offset + a * n;
                if let Err(e) = g.build(edge, &mut indices[o..o + n], &mut w0[o..o + n], &mut w1[o..o + n]) {
                    result = Err(e);
                }
            }
            result
        };
        let diameter = config.telescope.diameter as f64;
        for (g, wfs) in config.wfs.iter().enumerate() {
            let nodes = wfs.nodes();
            let spacing = diameter / wfs.fine_cells() as f64;
            let sensor_axes = |height: f64, source: SourceGrid| {
                let shift = wfs.direction.map(|d| d as f64 * height);
                interpolation::axes(nodes, spacing, wfs.guide_star.cone_factor(height), shift, source)
            };
            let offsets = (|l| axes.wfs_layer(config, g, l), |m| axes.wfs_dm(config, g, m));
            from_layers_and_mirrors(config, Target::Wfs(g), sensor_axes, offsets, &mut build)?;
        }
        for (m, dm) in config.dms.iter().enumerate() {
            let direction = config.fit_direction(m);
            for l in config.fit_layers(m) {
                let layer = &config.layers[l];
                let lever = layer.height as f64 - dm.height as f64;
                let shift = direction.map(|d| d as f64 * lever);
                let source = SourceGrid::layer(layer);
                let geometry = interpolation::axes(dm.actuators as usize, dm.pitch as f64, 1.0, shift, source);
                build(axes.fitting(config, m, l), geometry, Edge::Inside)
                    .map_err(outside(Grid::Layer(l), Target::Dm(m)))?;
            }
        }
        // Least-squares fit: every layer and mirror seen in each optimisation direction on the
        // pupil grid (no cone: the science objects are at infinity).
        let points = config.fit_grid_side();
        for (t, direction) in config.fit_directions().iter().enumerate() {
            let spacing = diameter / (points.max(2) - 1) as f64;
            let pupil_axes = |height: f64, source: SourceGrid| {
                interpolation::axes(points, spacing, 1.0, direction.map(|d| d as f64 * height), source)
            };
            let offsets = (|l| axes.direction_layer(config, t, l), |m| axes.direction_dm(config, t, m));
            from_layers_and_mirrors(config, Target::FitDirection(t), pupil_axes, offsets, &mut build)?;
        }
        Ok(())
    }

    /// The least-squares fit's pupil mask: 1 for grid points inside the annular pupil.
    fn fill_pupil_mask(config: &Config, layout: &Layout, masks: &mut [u8]) {
        let n = config.fit_grid_side();
        if n < 2 {
            return;
        }
        let diameter = config.telescope.diameter as f64;
        let spacing = diameter / (n - 1) as f64;
        let (outer, inner) = (diameter / 2.0, config.telescope.obstruction as f64 * diameter / 2.0);
        let mask = &mut masks[layout.plan.pupil.pupil_mask.range()];
        for (k, v) in mask.iter_mut().enumerate() {
            let x = ((k % n) as f64 - (n as f64 - 1.0) / 2.0) * spacing;
            let y = ((k / n) as f64 - (n as f64 - 1.0) / 2.0) * spacing;
            let r = libm::sqrt(x * x + y * y);
            // A point on the rim counts (half a cell of tolerance against rounding).
            *v = u8::from(r <= outer + 1e-9 && r >= inner - 1e-9);
        }
    }

    /// Writes alpha D by row band ([`BlockConstants`]: per layer and band the values of the
    /// band's first row, each its block's scale `j`, 0 for the approximation and the coarsest
    /// details); false when a value is not a normal positive f32.
    fn fill_prior(config: &Config, layout: &Layout, alpha: f64, tables: &mut [f32]) -> bool {
        let values = &mut tables[layout.plan.coefficient_tables.alpha_prior.range()];
        let mut normal = true;
        for (l, layer) in config.layers.iter().enumerate() {
            let (n, levels) = (layer.size as usize, config.levels_of(l));
            let kappa = prior::layer_factor(config, l);
            let gamma = layer.cn2_fraction as f64;
            let offset = config.coefficient_band_offset(l);
            for band in 0..wavelet::band_count(levels) {
                let row = wavelet::band_row(n, levels, band);
                for col in 0..n {
                    let (j, _) = wavelet::classify(n, levels, row, col);
                    let value = (alpha * prior::prior_weight(kappa, gamma, j)) as f32;
                    normal &= value.is_normal() && value > 0.0;
                    values[offset + band * n + col] = value;
                }
            }
        }
        normal
    }

    /// The configuration.
    pub fn config(&self) -> &Config<'a> {
        &self.config
    }

    /// The buffer layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The prior weight alpha in use.
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// Active subapertures of WFS g.
    pub fn active_count(&self, g: usize) -> u32 {
        self.active_count.get(g).copied().unwrap_or(0)
    }

    /// Per-subaperture active mask of WFS g.
    pub fn active(&self, g: usize) -> &'a [u8] {
        region(self.masks, self.layout.plan.wfs_masks[g].active)
    }

    /// Per-fine-cell illumination mask of WFS g.
    pub fn illuminated(&self, g: usize) -> &'a [u8] {
        region(self.masks, self.layout.plan.wfs_masks[g].illuminated)
    }

    /// alpha D, constant on every Mallat block ([`BlockConstants`]).
    pub fn prior(&self) -> BlockConstants<'_> {
        BlockConstants::new(&self.config, region(self.tables, self.layout.plan.coefficient_tables.alpha_prior))
    }

    fn separable(&self, offset: usize, target_n: usize, source_n: usize) -> Separable<'a> {
        let e = self.layout.plan.axes.entries as usize;
        Separable {
            source_n,
            x: interpolation::axis(self.indices, self.tables, e, offset, target_n),
            y: interpolation::axis(self.indices, self.tables, e, offset + target_n, target_n),
        }
    }

    /// P_{g,l}: layer l onto the node grid of WFS g.
    pub fn propagation(&self, g: usize, l: usize) -> Separable<'a> {
        let nodes = self.config.wfs[g].nodes();
        let n = self.config.layers[l].size as usize;
        self.separable(self.layout.plan.axes.wfs_layer(&self.config, g, l), nodes, n)
    }

    /// P^DM_{g,m}: mirror m onto the node grid of WFS g.
    pub fn mirror_propagation(&self, g: usize, m: usize) -> Separable<'a> {
        let nodes = self.config.wfs[g].nodes();
        let n = self.config.dms[m].actuators as usize;
        self.separable(self.layout.plan.axes.wfs_dm(&self.config, g, m), nodes, n)
    }

    /// DM fitting: layer l onto the actuators of mirror m (only for l in `fit_layers(m)`).
    pub fn fitting(&self, m: usize, l: usize) -> Separable<'a> {
        let na = self.config.dms[m].actuators as usize;
        let n = self.config.layers[l].size as usize;
        self.separable(self.layout.plan.axes.fitting(&self.config, m, l), na, n)
    }

    /// Least-squares fit: layer l seen in optimisation direction t on the pupil grid.
    pub fn direction_layer_propagation(&self, t: usize, l: usize) -> Separable<'a> {
        let n = self.config.layers[l].size as usize;
        let offset = self.layout.plan.axes.direction_layer(&self.config, t, l);
        self.separable(offset, self.config.fit_grid_side(), n)
    }

    /// Least-squares fit: DM m seen in optimisation direction t on the pupil grid.
    pub fn direction_mirror_propagation(&self, t: usize, m: usize) -> Separable<'a> {
        let n = self.config.dms[m].actuators as usize;
        let offset = self.layout.plan.axes.direction_dm(&self.config, t, m);
        self.separable(offset, self.config.fit_grid_side(), n)
    }

    /// Least-squares fit: the mask of the pupil grid.
    pub fn pupil_mask(&self) -> &'a [u8] {
        region(self.masks, self.layout.plan.pupil.pupil_mask)
    }

    /// Gamma of WFS g.
    pub fn shack_hartmann(&self, g: usize) -> ShackHartmann<'a> {
        let wfs = &self.config.wfs[g];
        ShackHartmann {
            subapertures: wfs.subapertures as usize,
            k: wfs.nodes_per_subaperture as usize,
            illuminated: self.illuminated(g),
            scale: region(self.tables, self.layout.plan.wfs_tables[g].subaperture_scale),
        }
    }

    /// C_eta^-1 of WFS g.
    pub fn noise(&self, g: usize) -> NoiseWeighting<'a> {
        let wfs = &self.config.wfs[g];
        let sigma = wfs.noise_sigma;
        NoiseWeighting {
            active: self.active(g),
            active_count: self.active_count(g),
            inverse_variance: 1.0 / (sigma * sigma),
            tip_tilt_blind: wfs.tip_tilt_blind,
            blocks: region(self.tables, self.layout.plan.wfs_tables[g].noise_blocks),
            projected: wfs.elongation.is_some_and(|e| e.weight == crate::config::ElongatedWeight::Projected),
        }
    }
}
