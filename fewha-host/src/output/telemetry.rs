//! Per-step telemetry of a run: the slopes the reconstructor saw, the DM commands it gave,
//! and the residual RMS in each probe direction, kept as f32 under a bound on memory, and
//! written as FITS images (`slopes.fits`, `commands.fits`, `residuals.fits`).
//!
//! A MAORY step has some 77,000 slope values and 18,693 commands (about 380 kB as f32), so
//! keeping every step of a long run is not an option: a [`Keep`] policy records every k-th
//! step and holds at most the last N of those (a ring), N chosen directly or from a byte
//! budget ([`Keep::within`]).
//!
//! Each file has an empty primary HDU with the run's keywords and two extensions: the data
//! (`SLOPES`, `COMMANDS` or `RESIDUALS`: a 2-D image of `rows x values`, one row per kept
//! step, oldest first, `BUNIT = 'nm'`, with keywords giving each WFS's, mirror's or probe's
//! place in a row) and `STEPS`, the step index of each row (i32). `slopes.fits` also has
//! `ACTIVE`, the reconstructor's active-subaperture masks; the slopes of the subapertures it
//! ignores are written as NaN, so a reader sees which values were used.

use std::collections::VecDeque;
use std::path::PathBuf;

use crate::files::fits::{self, Card, ImageHdu, Pixels};
use crate::files::{FileError, OutputDir, Problem};
use crate::presets::{Scenario, ARCSEC};

/// Where each sensor, mirror and probe sits in a telemetry row.
#[derive(Clone, Debug, PartialEq)]
pub struct TelemetryLayout {
    /// Subapertures across of each WFS (its slopes: `2 n_s^2`, x then y), in slope order.
    pub subapertures: Vec<u32>,
    /// Actuators across of each DM (its commands: `n_a^2`), in command order.
    pub actuators: Vec<u32>,
    /// Probe directions `[x, y]`, arcsec, in residual order.
    pub probes_arcsec: Vec<[f64; 2]>,
    /// Loop rate, Hz (step `t` is at time `t / rate`).
    pub loop_rate: f64,
    /// The reconstructor's active-subaperture masks, `n_s^2` per WFS in slope order (1: its
    /// two slopes are used; 0: ignored, written as NaN). Empty: every subaperture is used.
    pub active: Vec<u8>,
}

impl TelemetryLayout {
    /// The layout of a scenario, with its reconstructor's active-subaperture masks.
    pub fn from_scenario(scenario: &Scenario) -> Self {
        let p = &scenario.reconstructor;
        let active = p.active_masks().concat();
        Self {
            subapertures: p.wfs.iter().map(|w| w.subapertures).collect(),
            actuators: p.dms.iter().map(|d| d.actuators).collect(),
            probes_arcsec: scenario.simulation.probes.iter().map(|d| [d[0] / ARCSEC, d[1] / ARCSEC]).collect(),
            loop_rate: scenario.simulation.loop_rate,
            active,
        }
    }

    /// Sets the slopes of inactive subapertures in `slopes` (one row) to NaN.
    fn mark_unused(&self, slopes: &mut [f32]) {
        if self.active.is_empty() {
            return;
        }
        let (mut offset, mut mask) = (0, 0);
        for &ns in &self.subapertures {
            let n = ns as usize * ns as usize;
            for s in 0..n {
                if self.active.get(mask + s) == Some(&0) {
                    slopes[offset + s] = f32::NAN;
                    slopes[offset + n + s] = f32::NAN;
                }
            }
            offset += 2 * n;
            mask += n;
        }
    }

    /// Slope values per step.
    pub fn slopes(&self) -> usize {
        self.subapertures.iter().map(|&n| 2 * n as usize * n as usize).sum()
    }

    /// Commands per step.
    pub fn commands(&self) -> usize {
        self.actuators.iter().map(|&n| n as usize * n as usize).sum()
    }

    /// Probe directions.
    pub fn probes(&self) -> usize {
        self.probes_arcsec.len()
    }

    /// Bytes one kept step takes.
    pub fn row_bytes(&self) -> usize {
        4 * (self.slopes() + self.commands() + self.probes())
    }
}

/// Which steps are kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Keep {
    /// Record the steps whose index is a multiple of this (at least 1).
    pub every: usize,
    /// Hold at most this many recorded steps, dropping the oldest.
    pub last: usize,
}

impl Keep {
    /// Every `every`-th step, as many of the latest as fit in `budget_bytes` (at least one).
    pub fn within(budget_bytes: usize, every: usize, layout: &TelemetryLayout) -> Self {
        Self { every: every.max(1), last: (budget_bytes / layout.row_bytes().max(1)).max(1) }
    }
}

struct Row {
    step: usize,
    slopes: Vec<f32>,
    commands: Vec<f32>,
    residuals: Vec<f32>,
}

/// The telemetry of a run (see the module documentation).
pub struct Telemetry {
    layout: TelemetryLayout,
    keep: Keep,
    rows: VecDeque<Row>,
    dropped: usize,
}

impl Telemetry {
    /// Empty telemetry of the given layout and policy (`every` and `last` of 0 count as 1).
    pub fn new(layout: TelemetryLayout, keep: Keep) -> Self {
        let keep = Keep { every: keep.every.max(1), last: keep.last.max(1) };
        Self { layout, keep, rows: VecDeque::new(), dropped: 0 }
    }

    /// The layout.
    pub fn layout(&self) -> &TelemetryLayout {
        &self.layout
    }

    /// The policy.
    pub fn keep(&self) -> Keep {
        self.keep
    }

    /// Kept steps.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no step is kept.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Recorded steps dropped to respect `last`.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// The kept rows, oldest first: (step, slopes with NaN on the subapertures the
    /// reconstructor ignores, commands, residual RMS per probe in nm, NaN without evaluation).
    pub fn rows(&self) -> impl Iterator<Item = (usize, &[f32], &[f32], &[f32])> + '_ {
        self.rows.iter().map(|r| (r.step, r.slopes.as_slice(), r.commands.as_slice(), r.residuals.as_slice()))
    }

    /// The step indices kept, oldest first.
    pub fn steps(&self) -> impl Iterator<Item = usize> + '_ {
        self.rows.iter().map(|r| r.step)
    }

    /// Bytes held (at most `last` rows).
    pub fn memory_bytes(&self) -> usize {
        self.rows.len() * self.layout.row_bytes()
    }

    /// Records step `step` when it is a multiple of `every` (returns whether it was kept).
    /// `residual_rms_nm` is the residual RMS per probe, `None` at a step without evaluation
    /// (stored as NaN).
    ///
    /// # Panics
    ///
    /// When a slice's length is not the layout's.
    pub fn record(&mut self, step: usize, slopes: &[f32], commands: &[f32], residual_rms_nm: Option<&[f32]>) -> bool {
        assert_eq!(slopes.len(), self.layout.slopes(), "telemetry: slope vector length");
        assert_eq!(commands.len(), self.layout.commands(), "telemetry: command vector length");
        if let Some(r) = residual_rms_nm {
            assert_eq!(r.len(), self.layout.probes(), "telemetry: residuals per probe");
        }
        if !step.is_multiple_of(self.keep.every) {
            return false;
        }
        let mut row = if self.rows.len() >= self.keep.last {
            self.dropped += 1;
            self.rows.pop_front().expect("a full ring is not empty")
        } else {
            Row { step, slopes: Vec::new(), commands: Vec::new(), residuals: Vec::new() }
        };
        row.step = step;
        row.slopes.clear();
        row.slopes.extend_from_slice(slopes);
        self.layout.mark_unused(&mut row.slopes);
        row.commands.clear();
        row.commands.extend_from_slice(commands);
        row.residuals.clear();
        match residual_rms_nm {
            Some(r) => row.residuals.extend_from_slice(r),
            None => row.residuals.resize(self.layout.probes(), f32::NAN),
        }
        self.rows.push_back(row);
        true
    }

    /// [`Self::record`] with the residual RMS per probe in f64, as a run's observer sees it.
    pub fn record_frame(
        &mut self,
        step: usize,
        slopes: &[f32],
        commands: &[f32],
        residual_rms_nm: Option<&[f64]>,
    ) -> bool {
        let rms: Option<Vec<f32>> = residual_rms_nm.map(|r| r.iter().map(|v| *v as f32).collect());
        self.record(step, slopes, commands, rms.as_deref())
    }

    /// Writes `slopes.fits`, `commands.fits` and `residuals.fits` into `dir` (each
    /// atomically) and returns their paths.
    pub fn write_fits(&self, dir: &OutputDir) -> Result<Vec<PathBuf>, FileError> {
        self.write_fits_with(dir, &[])
    }

    /// [`Self::write_fits`] with `run` cards added to each primary header (the run's
    /// completeness, for one).
    pub fn write_fits_with(&self, dir: &OutputDir, run: &[Card]) -> Result<Vec<PathBuf>, FileError> {
        let steps: Vec<i32> =
            self.rows.iter().map(|r| i32::try_from(r.step)).collect::<Result<_, _>>().map_err(|_| {
                FileError::new(Problem::Unwritable("a step index exceeds the i32 range of STEPS".into()))
            })?;
        let n = self.rows.len();
        let l = &self.layout;
        let primary = |content: &str| {
            let mut cards = vec![
                Card::new("ORIGIN", "fewha", "FEWHA atmospheric tomography"),
                Card::new("CONTENT", content, ""),
                Card::new("NROWS", n, "kept steps (rows), oldest first"),
                Card::new("STEPEVRY", self.keep.every, "every this many steps recorded"),
                Card::new("KEEPLAST", self.keep.last, "at most this many rows kept"),
                Card::new("DROPPED", self.dropped, "recorded rows dropped by the cap"),
                Card::new("LOOPRATE", l.loop_rate, "[Hz] step t is at time t / LOOPRATE"),
            ];
            if let (Some(first), Some(last)) = (self.rows.front(), self.rows.back()) {
                cards.push(Card::new("FIRSTSTP", first.step, "step of the first row"));
                cards.push(Card::new("LASTSTP", last.step, "step of the last row"));
            }
            cards.extend(run.iter().cloned());
            cards.push(Card::comment("Extension 1: the data, rows x values; extension 2 STEPS: step of each row."));
            cards
        };
        let steps_hdu =
            || ImageHdu::i32("STEPS", &[n], &steps).card(Card::new("CONTENT", "step index of each row", ""));
        let mut written = Vec::with_capacity(3);

        let mut slopes = ImageHdu::with_pixels(
            "SLOPES",
            &[n, l.slopes()],
            Pixels::F32(self.rows.iter().map(|r| r.slopes.as_slice()).collect()),
        )
        .unit("nm")
        .card(Card::new("NWFS", l.subapertures.len(), "wavefront sensors"))
        .card(Card::comment("Per WFS: x slopes (NS^2, row-major), then y slopes; OPD across a subaperture."));
        let mut offset = 0;
        for (g, &ns) in l.subapertures.iter().enumerate() {
            let len = 2 * ns as usize * ns as usize;
            slopes = slopes
                .card(Card::new(&format!("WFS{}OFF", g + 1), offset, "first value in a row"))
                .card(Card::new(&format!("WFS{}LEN", g + 1), len, "values"))
                .card(Card::new(&format!("WFS{}NS", g + 1), ns, "subapertures across"));
            offset += len;
        }
        slopes = slopes.card(Card::comment(
            "NaN: slopes of subapertures the reconstructor does not use (0 in the ACTIVE extension).",
        ));
        let active: Vec<i32> = if l.active.is_empty() {
            vec![1; l.subapertures.iter().map(|&n| n as usize * n as usize).sum()]
        } else {
            l.active.iter().map(|&a| i32::from(a != 0)).collect()
        };
        let active_hdu = ImageHdu::i32("ACTIVE", &[active.len()], &active).card(Card::comment(
            "Per WFS in slope order, NS^2 values (row-major): 1 if the reconstructor uses the subaperture's slopes.",
        ));
        written.push(fits::write_file(dir, "slopes.fits", &primary("slopes"), &[slopes, steps_hdu(), active_hdu])?);

        let mut commands = ImageHdu::with_pixels(
            "COMMANDS",
            &[n, l.commands()],
            Pixels::F32(self.rows.iter().map(|r| r.commands.as_slice()).collect()),
        )
        .unit("nm")
        .card(Card::new("NDM", l.actuators.len(), "deformable mirrors"))
        .card(Card::comment("Per DM: NA^2 commands, row-major; nm of wavefront OPD (surface: half)."));
        let mut offset = 0;
        for (m, &na) in l.actuators.iter().enumerate() {
            let len = na as usize * na as usize;
            commands = commands
                .card(Card::new(&format!("DM{}OFF", m + 1), offset, "first value in a row"))
                .card(Card::new(&format!("DM{}LEN", m + 1), len, "values"))
                .card(Card::new(&format!("DM{}NA", m + 1), na, "actuators across"));
            offset += len;
        }
        written.push(fits::write_file(dir, "commands.fits", &primary("DM commands"), &[commands, steps_hdu()])?);

        let mut residuals = ImageHdu::with_pixels(
            "RESIDUALS",
            &[n, l.probes()],
            Pixels::F32(self.rows.iter().map(|r| r.residuals.as_slice()).collect()),
        )
        .unit("nm")
        .card(Card::new("NPROBE", l.probes(), "probe directions"))
        .card(Card::comment("Residual RMS per probe direction; NaN where the step was not evaluated."));
        if l.probes() <= 9999 {
            for (k, p) in l.probes_arcsec.iter().enumerate() {
                residuals = residuals
                    .card(Card::new(&format!("PRB{}X", k + 1), p[0], "[arcsec] probe direction x"))
                    .card(Card::new(&format!("PRB{}Y", k + 1), p[1], "[arcsec] probe direction y"));
            }
        }
        written.push(fits::write_file(dir, "residuals.fits", &primary("residual RMS"), &[residuals, steps_hdu()])?);
        Ok(written)
    }
}
