//! What one simulation run is given: the reconstructor's configuration (a [`Preset`], which
//! owns the lists a [`fewha_core::Config`] borrows) and the simulation's settings
//! ([`Simulation`]), together a [`Scenario`]. The built-in ones are in `crate::presets`; the
//! scenario file (`crate::files::scenario`) reads and writes them.

use fewha_core::config::{Basis, Control, Dm, Layer, Mode, Solver, Telescope, Wfs};
use fewha_core::Config;

use super::settings::Simulation;

/// A reconstructor configuration with the simulation around it.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The reconstructor.
    pub reconstructor: Preset,
    /// The simulation.
    pub simulation: Simulation,
}

impl Scenario {
    /// The grid the evaluation samples the pupil on: `pupil_samples` cell centres across the
    /// telescope's annulus.
    pub fn evaluation_grid(&self) -> super::pupil::PupilGrid {
        let t = &self.reconstructor.telescope;
        super::pupil::PupilGrid::cell_centres(t.diameter as f64, t.obstruction as f64, self.simulation.pupil_samples)
    }

    /// Runs `steps` time steps instead of the scenario's: a short run keeps at least three
    /// quarters of its steps for the averages, so the settling time is shortened to a quarter
    /// of the run where it was longer. Returns the settling time it replaced, if it did (the
    /// caller says so); check the scenario again afterwards.
    pub fn set_steps(&mut self, steps: usize) -> Option<usize> {
        self.simulation.steps = steps;
        let settle = self.simulation.settle.min(steps / 4);
        let before = self.simulation.settle;
        self.simulation.settle = settle;
        (settle != before).then_some(before)
    }
}

/// A configuration that owns its lists.
#[derive(Clone, Debug, PartialEq)]
pub struct Preset {
    /// Telescope.
    pub telescope: Telescope,
    /// Sensors.
    pub wfs: Vec<Wfs>,
    /// Layers.
    pub layers: Vec<Layer>,
    /// Mirrors.
    pub dms: Vec<Dm>,
    /// The AO mode and its directions.
    pub mode: PresetMode,
    /// The layers' wavelet basis.
    pub basis: Basis,
    /// Solver.
    pub solver: Solver,
    /// Control.
    pub control: Control,
    /// The active-subaperture masks the caller gives (`fewha_core::Config::subaperture_masks`:
    /// every sensor's `n_s^2` values, 1 = active), for example a host simulator's valid
    /// subapertures; `None` measures them from the pupil.
    pub subaperture_masks: Option<Vec<u8>>,
    /// The per-subaperture slope-noise covariances the caller gives
    /// (`fewha_core::Config::noise_covariances`: every sensor's `n_s^2` triples
    /// `[c_xx, c_xy, c_yy]`, nm^2), for example a host's calibrated noise; `None` uses each
    /// sensor's `noise_sigma`.
    pub noise_covariances: Option<Vec<f32>>,
}

/// The AO mode of a preset, owning its direction lists (lent to [`fewha_core::Mode`]).
#[derive(Clone, Debug, PartialEq)]
pub enum PresetMode {
    /// MCAO with as many layers as mirrors (direct fitting).
    Mcao,
    /// MCAO with the least-squares fit over optimisation directions (L > M).
    McaoFit(LeastSquaresFit),
    /// LTAO: one mirror correcting one science direction (radians).
    Ltao([f32; 2]),
    /// MOAO: one science direction per mirror (radians).
    Moao(Vec<[f32; 2]>),
}

/// The least-squares fit's settings (`fewha_core::Mode::McaoFit`).
#[derive(Clone, Debug, PartialEq)]
pub struct LeastSquaresFit {
    /// Optimisation directions, radians.
    pub directions: Vec<[f32; 2]>,
    /// Their weights.
    pub weights: Vec<f32>,
    /// CG iterations per step.
    pub iterations: u32,
}

impl Preset {
    /// The reconstructor's active-subaperture masks, `n_s^2` per sensor (1: its slopes are
    /// used): the given ones, else from the same illumination measurement the plan makes
    /// (`Wfs::active_subapertures`), without building a plan.
    pub fn active_masks(&self) -> Vec<Vec<u8>> {
        if let Some(given) = &self.subaperture_masks {
            let cfg = self.config();
            return (0..self.wfs.len()).map(|g| cfg.subaperture_mask_of(given, g).to_vec()).collect();
        }
        self.measured_masks()
    }

    /// The masks the pupil gives (each sensor's `illumination_threshold`), whether or not
    /// masks are given.
    pub fn measured_masks(&self) -> Vec<Vec<u8>> {
        self.wfs
            .iter()
            .map(|w| {
                let ns = w.subapertures as usize * w.subapertures as usize;
                let (mut active, mut cells) = (vec![0u8; ns], vec![0u8; w.illumination_scratch_len()]);
                // Both buffers have the lengths the sensor asks for: the only errors (buffer
                // lengths) cannot occur, and the count is the mask's own.
                let _count = w.active_subapertures(&self.telescope, &mut active, &mut cells);
                active
            })
            .collect()
    }

    /// The core configuration borrowing this preset's lists.
    pub fn config(&self) -> Config<'_> {
        let mode = match &self.mode {
            PresetMode::McaoFit(f) => {
                Mode::McaoFit { directions: &f.directions, weights: &f.weights, iterations: f.iterations }
            }
            PresetMode::Ltao(direction) => Mode::Ltao { direction: *direction },
            PresetMode::Moao(directions) => Mode::Moao { directions },
            PresetMode::Mcao => Mode::Mcao,
        };
        Config {
            telescope: self.telescope,
            wfs: &self.wfs,
            layers: &self.layers,
            dms: &self.dms,
            mode,
            basis: self.basis,
            solver: self.solver,
            control: self.control,
            subaperture_masks: self.subaperture_masks.as_deref(),
            noise_covariances: self.noise_covariances.as_deref(),
        }
    }
}
