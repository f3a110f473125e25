//! Where every buffer lives: the arenas a reconstructor works in and the regions inside them,
//! all computed by `const fn`s of the configuration.
//!
//! There are five arenas, each one caller-supplied slice:
//!
//! | arena | element | holds | lifetime |
//! |---|---|---|---|
//! | plan f32 | `f32` | interpolation weights, subaperture scales, alpha D, J^-1 | built once |
//! | plan u32 | `u32` | interpolation indices | built once |
//! | plan u8 | `u8` | active-subaperture and illuminated-cell masks | built once |
//! | state | `f32` | c, r, b, DM commands a^(0) and a^(-1) | carried between steps |
//! | scratch | `f32` | PCG vectors, layer grids, per-WFS and per-layer work space | one step |
//!
//! A firmware declares them as `static` arrays of `Layout::new(&CONFIG).plan_f32_len` (and so
//! on) elements. Per-unit regions (one per layer, WFS or DM) are disjoint, so executors can run
//! units concurrently. [`crate::footprint::Footprint`] lists the same regions by name.
//!
//! An interpolation axis table of `n` entries occupies `n` indices in the u32 arena at its
//! entry offset `o`, its first weights at `o` and its second weights at `entries + o` in the
//! plan f32 arena.

use crate::config::{Config, MAX_DMS, MAX_FIT_DIRECTIONS, MAX_LAYERS, MAX_WFS};
use crate::operators::shack_hartmann::ShackHartmann;
use crate::reduce::block_count;
use crate::wavelet;

/// A contiguous range of one arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Region {
    /// First element.
    pub offset: usize,
    /// Number of elements.
    pub len: usize,
}

impl Region {
    /// The empty region at offset 0.
    pub const EMPTY: Region = Region { offset: 0, len: 0 };

    /// One past the last element.
    pub const fn end(&self) -> usize {
        self.offset + self.len
    }

    /// The region as a range.
    pub const fn range(&self) -> core::ops::Range<usize> {
        self.offset..self.offset + self.len
    }
}

/// Appends regions to one arena.
struct Cursor {
    next: usize,
}

impl Cursor {
    const fn take(&mut self, len: usize) -> Region {
        let r = Region { offset: self.next, len };
        self.next += len;
        r
    }
}

/// The offsets and lengths of every buffer of a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Interpolation table entries in all (one index, two weights each).
    pub entries: usize,
    /// Entry offset of the x-axis table of (WFS g, layer l); the y axis follows at + nodes.
    pub wfs_layer_axis: [[usize; MAX_LAYERS]; MAX_WFS],
    /// Entry offset of the x-axis table of (WFS g, DM m) (pseudo-open-loop propagation).
    pub wfs_dm_axis: [[usize; MAX_DMS]; MAX_WFS],
    /// Entry offset of the x-axis table of (DM m, layer l) (fitting); only fitted pairs.
    pub fit_axis: [[usize; MAX_LAYERS]; MAX_DMS],
    /// Least-squares fit: entry offset of the x-axis table of (direction t, layer l) onto the
    /// fit's pupil grid.
    pub eval_layer_axis: [[usize; MAX_LAYERS]; MAX_FIT_DIRECTIONS],
    /// Least-squares fit: entry offset of the x-axis table of (direction t, DM m).
    pub eval_dm_axis: [[usize; MAX_DMS]; MAX_FIT_DIRECTIONS],

    /// Per WFS: the slope scale k / (illuminated cells) of each subaperture, 0 if inactive.
    pub subaperture_scale: [Region; MAX_WFS],
    /// Per elongated WFS: the 2 x 2 inverse noise covariance of each subaperture, `[a, b, c]`
    /// (`[[a, b], [b, c]]`) per subaperture (empty for a round spot).
    pub noise_blocks: [Region; MAX_WFS],
    /// alpha D, one value per coefficient.
    pub prior: Region,
    /// J^-1, one value per coefficient.
    pub preconditioner: Region,
    /// Length of the plan f32 arena.
    pub plan_f32_len: usize,
    /// Length of the plan u32 arena.
    pub plan_u32_len: usize,

    /// Per WFS: 1 for an active subaperture (n_s^2).
    pub active: [Region; MAX_WFS],
    /// Per WFS: 1 for an illuminated fine cell ((k n_s)^2).
    pub illuminated: [Region; MAX_WFS],
    /// Least-squares fit: 1 for a pupil-grid point inside the pupil.
    pub eval_mask: Region,
    /// Length of the plan u8 arena.
    pub plan_u8_len: usize,

    /// Wavelet coefficients c.
    pub coefficients: Region,
    /// Carried PCG residual r = b - M c.
    pub residual: Region,
    /// Right-hand side b of the previous step.
    pub rhs: Region,
    /// Current DM commands a^(0) (the latest output).
    pub commands: Region,
    /// Previous DM commands a^(-1).
    pub previous_commands: Region,
    /// Least-squares fit: the previous step's fitted commands (the CG's warm start).
    pub fit_commands: Region,
    /// Length of the state arena.
    pub state_len: usize,

    /// PCG z = J^-1 r (also the new right-hand side during the update).
    pub pcg_z: Region,
    /// PCG s = M z.
    pub pcg_mz: Region,
    /// PCG search direction p.
    pub pcg_p: Region,
    /// PCG q = M p.
    pub pcg_q: Region,
    /// Layer grids phi = W^T c.
    pub layer_grids: Region,
    /// Block partial sums of the two fused dot products.
    pub partials: Region,
    /// Per layer: the accumulated adjoint propagation (n^2).
    pub layer_accumulator: [Region; MAX_LAYERS],
    /// Per layer: wavelet scratch.
    pub layer_wavelet: [Region; MAX_LAYERS],
    /// Per layer: intermediate of the separable transposed interpolation.
    pub layer_interp: [Region; MAX_LAYERS],
    /// Per WFS: wavefront on the node grid.
    pub wfs_wavefront: [Region; MAX_WFS],
    /// Per WFS: slopes (x then y).
    pub wfs_slopes: [Region; MAX_WFS],
    /// Per WFS: Gamma^T C^-1 Gamma P phi on the node grid, read by the layer phase.
    pub wfs_adjoint: [Region; MAX_WFS],
    /// Per WFS: intermediate of the separable interpolation.
    pub wfs_interp: [Region; MAX_WFS],
    /// Per WFS: block partials of the tip-tilt means.
    pub wfs_partials: [Region; MAX_WFS],
    /// Per WFS: two padded rows of cell weights for Gamma^T.
    pub wfs_cells: [Region; MAX_WFS],
    /// Per DM: the fitted commands a~.
    pub dm_fit: [Region; MAX_DMS],
    /// Per DM: intermediate of the fitting interpolation.
    pub dm_interp: [Region; MAX_DMS],
    /// Least-squares fit, per direction: `w_t mask P^L_t phi` on the pupil grid.
    pub eval_target: [Region; MAX_FIT_DIRECTIONS],
    /// Least-squares fit, per direction: `w_t mask P^DM_t p` on the pupil grid.
    pub eval_wave: [Region; MAX_FIT_DIRECTIONS],
    /// Least-squares fit, per direction: intermediate of the interpolations.
    pub eval_interp: [Region; MAX_FIT_DIRECTIONS],
    /// Least-squares fit, per DM: intermediate of the transposed interpolation.
    pub dm_adjoint_interp: [Region; MAX_DMS],
    /// Least-squares fit: CG residual, direction, operator image, right-hand side (commands).
    pub fit_r: Region,
    /// See [`Layout::fit_r`].
    pub fit_p: Region,
    /// See [`Layout::fit_r`].
    pub fit_q: Region,
    /// See [`Layout::fit_r`].
    pub fit_y: Region,
    /// Length of the scratch arena.
    pub scratch_len: usize,
}

const fn max_layer_size(cfg: &Config) -> usize {
    let mut m = 0;
    let mut l = 0;
    while l < cfg.layers.len() {
        let n = cfg.layers[l].size as usize;
        if n > m {
            m = n;
        }
        l += 1;
    }
    m
}

const fn max_dm_size(cfg: &Config) -> usize {
    let mut m = 0;
    let mut i = 0;
    while i < cfg.dms.len() {
        let n = cfg.dms[i].actuators as usize;
        if n > m {
            m = n;
        }
        i += 1;
    }
    m
}

const fn max_wfs_nodes(cfg: &Config) -> usize {
    let mut m = 0;
    let mut g = 0;
    while g < cfg.wfs.len() {
        let n = cfg.wfs[g].nodes();
        if n > m {
            m = n;
        }
        g += 1;
    }
    m
}

impl Layout {
    /// The layout of a configuration. Counts beyond the core's capacities are ignored here
    /// (validation rejects them).
    pub const fn new(cfg: &Config) -> Layout {
        let n_wfs = min(cfg.wfs.len(), MAX_WFS);
        let n_layers = min(cfg.layers.len(), MAX_LAYERS);
        let n_dms = min(cfg.dms.len(), MAX_DMS);
        let n_coef = cfg.coefficient_len();
        let n_act = cfg.command_len();

        // Interpolation entries: per WFS, its layers then its DMs; then the fitting pairs.
        let mut entries = Cursor { next: 0 };
        let mut wfs_layer_axis = [[0; MAX_LAYERS]; MAX_WFS];
        let mut wfs_dm_axis = [[0; MAX_DMS]; MAX_WFS];
        let mut fit_axis = [[0; MAX_LAYERS]; MAX_DMS];
        let mut g = 0;
        while g < n_wfs {
            let nodes = cfg.wfs[g].nodes();
            let mut l = 0;
            while l < n_layers {
                wfs_layer_axis[g][l] = entries.take(2 * nodes).offset;
                l += 1;
            }
            let mut m = 0;
            while m < n_dms {
                wfs_dm_axis[g][m] = entries.take(2 * nodes).offset;
                m += 1;
            }
            g += 1;
        }
        let mut m = 0;
        while m < n_dms {
            let na = cfg.dms[m].actuators as usize;
            let fit = cfg.fit_layers(m);
            let mut l = fit.start;
            while l < fit.end && l < n_layers {
                fit_axis[m][l] = entries.take(2 * na).offset;
                l += 1;
            }
            m += 1;
        }
        let fit_directions = min(cfg.fit_directions().len(), MAX_FIT_DIRECTIONS);
        let n_eval = cfg.fit_grid_side();
        let mut eval_layer_axis = [[0; MAX_LAYERS]; MAX_FIT_DIRECTIONS];
        let mut eval_dm_axis = [[0; MAX_DMS]; MAX_FIT_DIRECTIONS];
        let mut t = 0;
        while t < fit_directions {
            let mut l = 0;
            while l < n_layers {
                eval_layer_axis[t][l] = entries.take(2 * n_eval).offset;
                l += 1;
            }
            let mut m = 0;
            while m < n_dms {
                eval_dm_axis[t][m] = entries.take(2 * n_eval).offset;
                m += 1;
            }
            t += 1;
        }
        let entries = entries.next;

        // Plan f32 arena: weights w0 (entries), w1 (entries), then per-WFS and per-coefficient.
        let mut f = Cursor { next: 2 * entries };
        let mut subaperture_scale = [Region::EMPTY; MAX_WFS];
        let mut noise_blocks = [Region::EMPTY; MAX_WFS];
        let mut b = Cursor { next: 0 };
        let mut active = [Region::EMPTY; MAX_WFS];
        let mut illuminated = [Region::EMPTY; MAX_WFS];
        let mut g = 0;
        while g < n_wfs {
            let ns = cfg.wfs[g].subapertures as usize;
            let nf = cfg.wfs[g].fine_cells();
            subaperture_scale[g] = f.take(ns * ns);
            if cfg.wfs[g].elongation.is_some() {
                noise_blocks[g] = f.take(3 * ns * ns);
            }
            active[g] = b.take(ns * ns);
            illuminated[g] = b.take(nf * nf);
            g += 1;
        }
        let prior = f.take(n_coef);
        let preconditioner = f.take(n_coef);
        let eval_mask = b.take(if fit_directions > 0 { n_eval * n_eval } else { 0 });

        // State.
        let mut s = Cursor { next: 0 };
        let coefficients = s.take(n_coef);
        let residual = s.take(n_coef);
        let rhs = s.take(n_coef);
        let commands = s.take(n_act);
        let previous_commands = s.take(n_act);
        let fitted = if fit_directions > 0 { n_act } else { 0 };
        let fit_commands = s.take(fitted);

        // Scratch.
        let max_layer = max_layer_size(cfg);
        let max_nodes = max_wfs_nodes(cfg);
        let max_dm = max_dm_size(cfg);
        let max_source = if max_layer > max_dm { max_layer } else { max_dm };
        let mut w = Cursor { next: 0 };
        let pcg_z = w.take(n_coef);
        let pcg_mz = w.take(n_coef);
        let pcg_p = w.take(n_coef);
        let pcg_q = w.take(n_coef);
        let layer_grids = w.take(n_coef);
        let partials = w.take(2 * block_count(n_coef));
        let mut layer_accumulator = [Region::EMPTY; MAX_LAYERS];
        let mut layer_wavelet = [Region::EMPTY; MAX_LAYERS];
        let mut layer_interp = [Region::EMPTY; MAX_LAYERS];
        let mut l = 0;
        while l < n_layers {
            let n = cfg.layers[l].size as usize;
            layer_accumulator[l] = w.take(n * n);
            layer_wavelet[l] = w.take(wavelet::scratch_len(n));
            layer_interp[l] = w.take(n * max_nodes);
            l += 1;
        }
        let mut wfs_wavefront = [Region::EMPTY; MAX_WFS];
        let mut wfs_slopes = [Region::EMPTY; MAX_WFS];
        let mut wfs_adjoint = [Region::EMPTY; MAX_WFS];
        let mut wfs_interp = [Region::EMPTY; MAX_WFS];
        let mut wfs_partials = [Region::EMPTY; MAX_WFS];
        let mut wfs_cells = [Region::EMPTY; MAX_WFS];
        let mut g = 0;
        while g < n_wfs {
            let nn = cfg.wfs[g].nodes();
            let ns = cfg.wfs[g].subapertures as usize;
            wfs_wavefront[g] = w.take(nn * nn);
            wfs_slopes[g] = w.take(2 * ns * ns);
            wfs_adjoint[g] = w.take(nn * nn);
            wfs_interp[g] = w.take(max_source * nn);
            wfs_partials[g] = w.take(2 * block_count(ns * ns));
            wfs_cells[g] = w.take(ShackHartmann::adjoint_scratch_len(cfg.wfs[g].fine_cells()));
            g += 1;
        }
        let mut dm_fit = [Region::EMPTY; MAX_DMS];
        let mut dm_interp = [Region::EMPTY; MAX_DMS];
        let mut m = 0;
        while m < n_dms {
            let na = cfg.dms[m].actuators as usize;
            dm_fit[m] = w.take(na * na);
            dm_interp[m] = w.take(max_layer * na);
            m += 1;
        }
        let mut eval_target = [Region::EMPTY; MAX_FIT_DIRECTIONS];
        let mut eval_wave = [Region::EMPTY; MAX_FIT_DIRECTIONS];
        let mut eval_interp = [Region::EMPTY; MAX_FIT_DIRECTIONS];
        let mut t = 0;
        while t < fit_directions {
            eval_target[t] = w.take(n_eval * n_eval);
            eval_wave[t] = w.take(n_eval * n_eval);
            eval_interp[t] = w.take(max_source * n_eval);
            t += 1;
        }
        let mut dm_adjoint_interp = [Region::EMPTY; MAX_DMS];
        let mut m = 0;
        while m < n_dms && fit_directions > 0 {
            dm_adjoint_interp[m] = w.take(cfg.dms[m].actuators as usize * n_eval);
            m += 1;
        }
        let fit_r = w.take(fitted);
        let fit_p = w.take(fitted);
        let fit_q = w.take(fitted);
        let fit_y = w.take(fitted);

        Layout {
            entries,
            wfs_layer_axis,
            wfs_dm_axis,
            fit_axis,
            eval_layer_axis,
            eval_dm_axis,
            subaperture_scale,
            noise_blocks,
            prior,
            preconditioner,
            plan_f32_len: f.next,
            plan_u32_len: entries,
            active,
            illuminated,
            eval_mask,
            plan_u8_len: b.next,
            coefficients,
            residual,
            rhs,
            commands,
            previous_commands,
            fit_commands,
            state_len: s.next,
            pcg_z,
            pcg_mz,
            pcg_p,
            pcg_q,
            layer_grids,
            partials,
            layer_accumulator,
            layer_wavelet,
            layer_interp,
            wfs_wavefront,
            wfs_slopes,
            wfs_adjoint,
            wfs_interp,
            wfs_partials,
            wfs_cells,
            dm_fit,
            dm_interp,
            eval_target,
            eval_wave,
            eval_interp,
            dm_adjoint_interp,
            fit_r,
            fit_p,
            fit_q,
            fit_y,
            scratch_len: w.next,
        }
    }
}

const fn min(a: usize, b: usize) -> usize {
    if a < b {
        a
    } else {
        b
    }
}
