//! The run summary: what was simulated (the configuration in brief, its sizes and memory),
//! and what came out (Strehl and residual RMS per probe direction and over the field, the
//! reconstruction's timing). Written as `summary.json` by [`to_json`].
//!
//! Units: directions in arcsec, heights and lengths in metres, RMS in nanometres of optical
//! path difference, Strehl ratios as fractions (0 to 1) at the evaluation wavelength, times
//! in milliseconds, memory in bytes. A non-finite number is written as JSON `null`.

use super::provenance::Provenance;
use fewha_core::config::GuideStar;
use fewha_core::footprint::{Class, Footprint};
use serde::{Deserialize, Serialize};

use crate::presets::{Preset, Scenario, ARCSEC};
use crate::sim::budget::ErrorBudget;
use crate::sim::evaluation::in_central_arcmin;
use crate::sim::run::RunResult;
use crate::sim::seeing_psf::SeeingPsf;

/// The summary of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The scenario's name (a built-in name or the configuration file).
    pub scenario: String,
    /// The configuration in brief.
    pub configuration: ConfigurationSummary,
    /// The regularisation weight alpha the plan used.
    pub alpha: f64,
    /// Time steps asked for.
    pub steps: usize,
    /// Time steps run: `steps`, or fewer when the run was interrupted.
    #[serde(default)]
    pub steps_done: usize,
    /// Whether the run did all its steps (false: interrupted, the figures are those of the
    /// steps done).
    #[serde(default = "complete_by_default")]
    pub complete: bool,
    /// Steps discarded before the long-exposure averages (`settle_steps`; `settle` in
    /// summaries before it said its unit).
    #[serde(rename = "settle_steps", alias = "settle")]
    pub settle: usize,
    /// Frames the reconstructor rejected (a bad frame holds the mirrors: docs/reliability.md).
    #[serde(default)]
    pub bad_frames: usize,
    /// Why the figures are absent (`null` in the JSON, NaN in memory), when the run measured
    /// nothing: interrupted before the long exposure began, or a wavefront that was not
    /// finite. Absent when the figures were measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub not_measured: Option<String>,
    /// Loop rate, Hz.
    pub loop_rate_hz: f64,
    /// Headline evaluation wavelength (the first of `wavelengths_um`), micrometres.
    pub wavelength_um: f64,
    /// Every evaluation wavelength, micrometres.
    #[serde(default)]
    pub wavelengths_um: Vec<f64>,
    /// The diffraction limit per wavelength (with the PSFs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub diffraction_limit: Vec<DiffractionLimit>,
    /// One record per probe direction, in the simulation's order.
    pub probes: Vec<ProbeRecord>,
    /// Means over the field.
    pub field: FieldMeans,
    /// Wall time of one reconstruction (slopes to commands), ms.
    pub reconstruction_ms: TimeStats,
    /// Wall time of the rest of one simulated step (atmosphere, sensors, mirrors,
    /// evaluation), ms.
    pub simulation_ms: TimeStats,
    /// The telemetry written with `--out` (absent without it): rows kept and rows recorded
    /// but dropped by the memory cap (the oldest go first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub telemetry: Option<TelemetryRows>,
    /// Where the numbers come from: version, commit, date, scenario, seed, atmosphere.
    #[serde(default)]
    pub provenance: Provenance,
    /// The first evaluation time (s) at which the field-mean residual RMS came within 20 %
    /// of its long-exposure mean (`None` when it never did, or nothing was averaged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_time_s: Option<f64>,
    /// The error budget (`simulate --budget`; absent without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget: Option<ErrorBudget>,
    /// What the run asked of each mirror's stroke, in configuration order (docs/simulation.md,
    /// "Mirror stroke").
    #[serde(default)]
    pub stroke: Vec<StrokeSummary>,
    /// The atmosphere the screens realise beside the one requested (docs/simulation.md,
    /// "The realised atmosphere"); absent in summaries written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realised_atmosphere: Option<RealisedAtmosphere>,
    /// With several seeds: every figure's mean and standard deviation over them (this
    /// summary is the first seed's run; docs/simulation.md, "Several seeds").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeds: Option<super::seeds::SeedStatistics>,
}

/// r0, theta0 and tau0 at 500 nm along the line of sight, requested (the profile's) and
/// realised (the screens'), and each true layer's realised r0 (`None`: a layer of no
/// strength, or one too small to measure).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RealisedAtmosphere {
    /// The requested r0, m.
    pub requested_r0_m: f64,
    /// The realised r0, m.
    pub r0_m: Option<f64>,
    /// The requested isoplanatic angle, arcsec.
    pub requested_theta0_arcsec: f64,
    /// The realised isoplanatic angle, arcsec.
    pub theta0_arcsec: Option<f64>,
    /// The requested coherence time, ms.
    pub requested_tau0_ms: f64,
    /// The realised coherence time, ms.
    pub tau0_ms: Option<f64>,
    /// Each true layer's realised r0, m.
    pub layer_r0_m: Vec<Option<f64>>,
}

impl RealisedAtmosphere {
    /// The requested and realised figures of `result`'s screens (`None` before any screen).
    fn of_run(scenario: &Scenario, result: &RunResult) -> Option<Self> {
        if result.realised_layer_r0.is_empty() {
            return None;
        }
        let asked = &scenario.simulation.atmosphere;
        let got = asked.realised(&result.realised_layer_r0);
        let finite = |v: f64| v.is_finite().then_some(v);
        Some(RealisedAtmosphere {
            requested_r0_m: asked.r0,
            r0_m: finite(got.r0),
            requested_theta0_arcsec: asked.isoplanatic_angle() / ARCSEC,
            theta0_arcsec: finite(got.isoplanatic_angle() / ARCSEC),
            requested_tau0_ms: asked.coherence_time() * 1e3,
            tau0_ms: finite(got.coherence_time() * 1e3),
            layer_r0_m: result.realised_layer_r0.iter().map(|&r| finite(r)).collect(),
        })
    }
}

/// One mirror's stroke over every step of the run, micrometres of the mechanical surface
/// (half the commands' optical path).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrokeSummary {
    /// The mirror's conjugation height, m.
    pub height_m: f64,
    /// The largest peak to valley of its actuators' pushes in one step.
    pub peak_to_valley_um: f64,
    /// The largest difference between neighbouring actuators in one step.
    pub inter_actuator_um: f64,
    /// The scenario's limit (`simulation.mirror_stroke_um`), absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_um: Option<f64>,
    /// The scenario's inter-actuator limit, absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inter_actuator_limit_um: Option<f64>,
    /// Steps that asked more than `limit_um` (0 without a limit).
    pub steps_beyond_limit: usize,
    /// Steps that asked more than `inter_actuator_limit_um`.
    pub steps_beyond_inter_actuator_limit: usize,
}

impl StrokeSummary {
    /// One record per mirror of `result`'s stroke, with `sim`'s limits.
    fn of_run(scenario: &Scenario, result: &RunResult) -> Vec<Self> {
        let sim = &scenario.simulation;
        let um = |metres: Option<f64>| metres.map(crate::sim::units::micrometres_from_metres);
        scenario
            .reconstructor
            .dms
            .iter()
            .zip(&result.stroke.mirrors)
            .map(|(dm, s)| StrokeSummary {
                height_m: decimal(dm.height),
                peak_to_valley_um: s.peak_to_valley_nm / 1e3,
                inter_actuator_um: s.inter_actuator_nm / 1e3,
                limit_um: um(sim.mirror_stroke),
                inter_actuator_limit_um: um(sim.inter_actuator_stroke),
                steps_beyond_limit: s.steps_beyond_stroke,
                steps_beyond_inter_actuator_limit: s.steps_beyond_inter_actuator,
            })
            .collect()
    }
}

impl Summary {
    /// The summary of a run `result` of `scenario` named `name`: what `fewha simulate`
    /// prints and writes, and what the Python `simulate` returns (one definition for both).
    ///
    /// # Errors
    ///
    /// The configuration's (its footprint cannot be laid out), which a run that happened
    /// cannot have.
    pub fn of_run(
        name: String,
        scenario: &Scenario,
        result: &RunResult,
        telemetry: Option<TelemetryRows>,
    ) -> Result<Self, fewha_core::Error> {
        let sim = &scenario.simulation;
        let grid = scenario.evaluation_grid();
        // The uncorrected PSF is the ensemble's, analytic (docs/simulation.md, "The
        // uncorrected PSF"): the same in every direction, once per wavelength computed.
        let telescope = &scenario.reconstructor.telescope;
        let seeing: Vec<SeeingPsf> = result
            .psfs
            .iter()
            .map(|set| {
                let atmosphere = &sim.atmosphere;
                let (d, obstruction) = (f64::from(telescope.diameter), f64::from(telescope.obstruction));
                SeeingPsf::new(d, obstruction, atmosphere.r0, atmosphere.outer_scale, set.wavelength())
            })
            .collect();
        let probes: Vec<ProbeRecord> = result
            .probes
            .iter()
            .zip(&sim.probes)
            .enumerate()
            .map(|(i, (p, d))| {
                let (corrected, open) = (p.residual(), p.open_residual());
                let (order_rms, open_order_rms) = p.order_rms();
                ProbeRecord {
                    direction_arcsec: [d[0] / ARCSEC, d[1] / ARCSEC],
                    strehl: p.strehl(),
                    rms_nm: corrected.piston_removed,
                    uncorrected_strehl: p.open_strehl(),
                    uncorrected_rms_nm: open.piston_removed,
                    tip_tilt_rms_nm: corrected.tip_tilt,
                    tip_tilt_jitter_mas: grid.jitter_per_axis(corrected.tip_tilt) / ARCSEC * 1e3,
                    tip_tilt_removed_rms_nm: corrected.tip_tilt_removed,
                    uncorrected_tip_tilt_rms_nm: open.tip_tilt,
                    uncorrected_tip_tilt_removed_rms_nm: open.tip_tilt_removed,
                    psf_strehl: result.psfs.first().and_then(|set| set.corrected.get(i)).map(|psf| psf.strehl()),
                    zernike_order_rms_nm: order_rms,
                    uncorrected_zernike_order_rms_nm: open_order_rms,
                    strehl_by_wavelength: (0..sim.wavelengths.len()).map(|k| p.strehl_at(k)).collect(),
                    uncorrected_strehl_by_wavelength: (0..sim.wavelengths.len()).map(|k| p.open_strehl_at(k)).collect(),
                    psf: result
                        .psfs
                        .iter()
                        .zip(&seeing)
                        .filter_map(|(set, open)| {
                            let c = set.corrected.get(i)?;
                            let mas = set.diffraction.pixel_radians() / ARCSEC * 1e3;
                            let fc = c.figures();
                            Some(PsfRecord {
                                wavelength_um: set.wavelength() * 1e6,
                                strehl: c.strehl(),
                                fwhm_mas: fc.fwhm * mas,
                                ee50_radius_mas: fc.ee50_radius * mas,
                                uncorrected_strehl: open.strehl,
                                uncorrected_fwhm_mas: open.fwhm / ARCSEC * 1e3,
                                uncorrected_ee50_radius_mas: open.ee50_radius / ARCSEC * 1e3,
                            })
                        })
                        .collect(),
                }
            })
            .collect();
        let provenance = Provenance::now(&name, scenario, Some(result.started));
        Ok(Summary {
            provenance,
            scenario: name,
            configuration: ConfigurationSummary::new(&scenario.reconstructor)?,
            alpha: result.alpha as f64,
            steps: sim.steps,
            steps_done: result.steps_done,
            complete: result.steps_done == sim.steps,
            settle: sim.settle,
            bad_frames: result.bad_frames,
            not_measured: not_measured(sim, result, &probes),
            loop_rate_hz: sim.loop_rate,
            wavelength_um: sim.wavelength() * 1e6,
            wavelengths_um: sim.wavelengths.iter().map(|w| w * 1e6).collect(),
            diffraction_limit: result
                .psfs
                .iter()
                .map(|set| {
                    let mas = set.diffraction.pixel_radians() / ARCSEC * 1e3;
                    let f = set.diffraction.figures();
                    DiffractionLimit {
                        wavelength_um: set.wavelength() * 1e6,
                        fwhm_mas: f.fwhm * mas,
                        ee50_radius_mas: f.ee50_radius * mas,
                        pixel_mas: mas,
                    }
                })
                .collect(),
            field: FieldMeans::from_probes(&probes),
            probes,
            reconstruction_ms: TimeStats::from_samples(&result.step_ms),
            simulation_ms: TimeStats::from_samples(&result.simulation_ms),
            stroke: StrokeSummary::of_run(scenario, result),
            realised_atmosphere: RealisedAtmosphere::of_run(scenario, result),
            telemetry,
            settling_time_s: settling_time(result),
            budget: None,
            seeds: None,
        })
    }
}

/// How close to its long-exposure mean the field-mean RMS must come to count as settled.
pub const SETTLED_WITHIN: f64 = 1.2;

/// The first evaluation time at which the field-mean RMS is within [`SETTLED_WITHIN`] of the
/// RMS of its long exposure (the mean variance over probes and evaluations after `settle`).
fn settling_time(result: &RunResult) -> Option<f64> {
    let probes = result.probes.len();
    if probes == 0 || result.probes.iter().all(|p| p.count == 0) {
        return None;
    }
    let long = result.field_rms();
    result
        .times
        .iter()
        .zip(&result.rms_series)
        .find(|(_, rms)| {
            (rms.iter().map(|r| r * r).sum::<f64>() / rms.len().max(1) as f64).sqrt() <= SETTLED_WITHIN * long
        })
        .map(|(t, _)| *t)
}

/// An f32 value as the f64 of its shortest decimal (`0.6`, not `0.6000000238418579`): what
/// the configuration said, not the binary expansion of its single-precision rounding.
fn decimal(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x as f64)
}

/// A derived f64 (from an f32) with 9 significant digits, f32's precision: no digits that
/// only restate the single-precision rounding.
fn shortest(x: f64) -> f64 {
    format!("{x:.8e}").parse().unwrap_or(x)
}

fn complete_by_default() -> bool {
    true
}

/// What the telemetry files hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TelemetryRows {
    /// Rows (recorded steps) in the files.
    pub kept: usize,
    /// Recorded steps dropped to stay within the cap.
    pub dropped: usize,
    /// Every how many steps a row is recorded.
    pub every: usize,
}

/// The configuration in brief.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConfigurationSummary {
    /// `"mcao"`, `"ltao"` or `"moao"`.
    pub mode: String,
    /// The sensors, in slope-vector order.
    pub wfs: Vec<WfsSummary>,
    /// The reconstructed layers.
    pub layers: Vec<LayerSummary>,
    /// The mirrors, in command-vector order.
    pub dms: Vec<DmSummary>,
    /// PCG iterations per step.
    pub iterations: u32,
    /// Wavelet coefficients (the unknowns).
    pub coefficients: usize,
    /// Slope values per step (every subaperture, active or not).
    pub slopes: usize,
    /// Actuator commands per step.
    pub commands: usize,
    /// The reconstructor's memory.
    pub footprint: FootprintSummary,
}

/// One wavefront sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WfsSummary {
    /// `"laser"` or `"natural"`.
    pub kind: String,
    /// Laser spot height, metres (`None` for a natural guide star).
    pub height_m: Option<f64>,
    /// Subapertures across the diameter, n_s.
    pub subapertures: u32,
    /// Finite-element nodes per subaperture side, k.
    pub nodes_per_subaperture: u32,
    /// Nodes per side of the sensor's grid, k n_s + 1.
    pub nodes: usize,
    /// Guide-star direction `[x, y]`, arcsec.
    pub direction_arcsec: [f64; 2],
    /// Slope noise standard deviation, nm of OPD per subaperture.
    pub noise_nm: f64,
    /// Subapertures whose slopes the reconstructor uses (illuminated enough); the others'
    /// slopes are ignored, and written as NaN in the telemetry (`ACTIVE` in `slopes.fits`).
    #[serde(default)]
    pub active_subapertures: u32,
}

/// One reconstructed layer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayerSummary {
    /// Height, metres.
    pub height_m: f64,
    /// Fraction of the C_n^2.
    pub fraction: f64,
    /// Grid points per side.
    pub size: u32,
    /// Grid spacing, metres.
    pub spacing_m: f64,
}

/// One deformable mirror.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DmSummary {
    /// Conjugation height, metres.
    pub height_m: f64,
    /// Actuators per side.
    pub actuators: u32,
    /// Actuator pitch, metres.
    pub pitch_m: f64,
}

/// Memory by class, bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FootprintSummary {
    /// Built once, immutable.
    pub plan_bytes: usize,
    /// Carried between steps.
    pub state_bytes: usize,
    /// Reused by every step.
    pub scratch_bytes: usize,
    /// All of it.
    pub total_bytes: usize,
}

/// The results in one probe direction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProbeRecord {
    /// Direction `[x, y]`, arcsec.
    pub direction_arcsec: [f64; 2],
    /// Long-exposure Strehl ratio with correction.
    pub strehl: f64,
    /// Residual RMS with correction, nm.
    pub rms_nm: f64,
    /// Strehl ratio without correction.
    pub uncorrected_strehl: f64,
    /// RMS without correction, nm.
    pub uncorrected_rms_nm: f64,
    /// The corrected residual's tip-tilt (its least-squares plane) RMS, nm.
    #[serde(default)]
    pub tip_tilt_rms_nm: f64,
    /// The corrected residual's tip-tilt as the image's jitter: RMS per axis, mas
    /// (`PupilGrid::jitter_per_axis` of `tip_tilt_rms_nm`).
    #[serde(default)]
    pub tip_tilt_jitter_mas: f64,
    /// The corrected residual's RMS with piston and tip-tilt removed, nm
    /// (`tip_tilt^2 + tip_tilt_removed^2 = rms^2`).
    #[serde(default)]
    pub tip_tilt_removed_rms_nm: f64,
    /// The same two without correction, nm.
    #[serde(default)]
    pub uncorrected_tip_tilt_rms_nm: f64,
    /// Without correction, piston and tip-tilt removed, nm.
    #[serde(default)]
    pub uncorrected_tip_tilt_removed_rms_nm: f64,
    /// Strehl ratio of the long-exposure FFT point-spread function, when computed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub psf_strehl: Option<f64>,
    /// Long-exposure Strehl (extended Marechal) at each evaluation wavelength
    /// (`wavelengths_um` order; the first is `strehl`).
    #[serde(default)]
    pub strehl_by_wavelength: Vec<f64>,
    /// The same without correction.
    #[serde(default)]
    pub uncorrected_strehl_by_wavelength: Vec<f64>,
    /// The FFT PSFs' figures per wavelength, when computed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub psf: Vec<PsfRecord>,
    /// The corrected residual's RMS per Zernike radial order, 1 (tip-tilt) first, nm: the
    /// modal spectrum (docs/simulation.md, "The modal spectrum").
    #[serde(default)]
    pub zernike_order_rms_nm: Vec<f64>,
    /// The same without correction.
    #[serde(default)]
    pub uncorrected_zernike_order_rms_nm: Vec<f64>,
}

/// A probe's long-exposure PSF at one wavelength, corrected and uncorrected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PsfRecord {
    /// Wavelength, micrometres.
    pub wavelength_um: f64,
    /// Corrected: peak over the diffraction-limited peak.
    pub strehl: f64,
    /// Corrected: full width at half maximum, milliarcseconds.
    pub fwhm_mas: f64,
    /// Corrected: radius about the axis enclosing half the light, milliarcseconds.
    pub ee50_radius_mas: f64,
    /// Uncorrected: the seeing-limited long exposure's peak over the diffraction-limited
    /// peak (the ensemble PSF from the telescope's and the atmosphere's OTF, analytic, with
    /// no field of view to wrap around: [`crate::sim::seeing_psf`]).
    pub uncorrected_strehl: f64,
    /// Uncorrected: the seeing-limited FWHM, milliarcseconds.
    pub uncorrected_fwhm_mas: f64,
    /// Uncorrected: the seeing-limited half-light radius, milliarcseconds.
    pub uncorrected_ee50_radius_mas: f64,
}

/// The diffraction limit at one wavelength.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiffractionLimit {
    /// Wavelength, micrometres.
    pub wavelength_um: f64,
    /// FWHM of the diffraction-limited PSF, milliarcseconds.
    pub fwhm_mas: f64,
    /// Its half-light radius, milliarcseconds.
    pub ee50_radius_mas: f64,
    /// PSF pixel size, milliarcseconds (`lambda / (2 D)`).
    pub pixel_mas: f64,
}

/// Means of the probe records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FieldMeans {
    /// Over all probes (`None` when there are none).
    pub all: Option<Means>,
    /// Over the probes within the central 1 arcmin diameter (|direction| <= 30 arcsec).
    pub central_arcmin: Option<Means>,
}

/// Means over a set of probes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Means {
    /// Probes averaged.
    pub probes: usize,
    /// Mean corrected Strehl.
    pub strehl: f64,
    /// The field's corrected RMS, nm: the square root of the probes' mean variance (one
    /// definition with the error budget's field terms and `RunResult::field_rms`).
    pub rms_nm: f64,
    /// Mean uncorrected Strehl.
    pub uncorrected_strehl: f64,
    /// The field's uncorrected RMS, nm (the square root of the mean variance).
    pub uncorrected_rms_nm: f64,
    /// Mean corrected Strehl at each evaluation wavelength.
    #[serde(default)]
    pub strehl_by_wavelength: Vec<f64>,
}

/// Statistics of per-step times, ms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeStats {
    /// Samples.
    pub count: usize,
    /// Median.
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl TimeStats {
    /// The statistics of `samples_ms` (NaN entries are ignored); all zero when empty.
    pub fn from_samples(samples_ms: &[f64]) -> Self {
        let mut sorted: Vec<f64> = samples_ms.iter().copied().filter(|v| !v.is_nan()).collect();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        if n == 0 {
            return Self { count: 0, median: 0.0, p99: 0.0, max: 0.0, mean: 0.0 };
        }
        let median = if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) };
        // Nearest rank: the smallest value with at least 99 % of the samples at or below it.
        let rank = (0.99 * n as f64).ceil() as usize;
        Self {
            count: n,
            median,
            p99: sorted[rank.clamp(1, n) - 1],
            max: sorted[n - 1],
            mean: sorted.iter().sum::<f64>() / n as f64,
        }
    }
}

impl Means {
    /// The means of `records` (`None` when empty).
    pub fn of<'a>(records: impl IntoIterator<Item = &'a ProbeRecord>) -> Option<Self> {
        let mut m = Means {
            probes: 0,
            strehl: 0.0,
            rms_nm: 0.0,
            uncorrected_strehl: 0.0,
            uncorrected_rms_nm: 0.0,
            strehl_by_wavelength: Vec::new(),
        };
        for r in records {
            m.probes += 1;
            m.strehl_by_wavelength.resize(r.strehl_by_wavelength.len(), 0.0);
            m.strehl_by_wavelength.iter_mut().zip(&r.strehl_by_wavelength).for_each(|(a, b)| *a += b);
            m.strehl += r.strehl;
            m.rms_nm += r.rms_nm * r.rms_nm;
            m.uncorrected_strehl += r.uncorrected_strehl;
            m.uncorrected_rms_nm += r.uncorrected_rms_nm * r.uncorrected_rms_nm;
        }
        if m.probes == 0 {
            return None;
        }
        let n = m.probes as f64;
        m.strehl /= n;
        m.rms_nm = (m.rms_nm / n).sqrt();
        m.uncorrected_strehl /= n;
        m.uncorrected_rms_nm = (m.uncorrected_rms_nm / n).sqrt();
        m.strehl_by_wavelength.iter_mut().for_each(|s| *s /= n);
        Some(m)
    }
}

impl FieldMeans {
    /// Means over all probes and over the central 1 arcmin diameter.
    pub fn from_probes(records: &[ProbeRecord]) -> Self {
        let central = |r: &&ProbeRecord| in_central_arcmin(r.direction_arcsec);
        Self { all: Means::of(records), central_arcmin: Means::of(records.iter().filter(central)) }
    }
}

impl ConfigurationSummary {
    /// The summary of a preset: its lists, sizes and memory footprint.
    ///
    /// # Errors
    ///
    /// The configuration's layout errors (a list beyond the core's capacities).
    pub fn new(preset: &Preset) -> Result<Self, fewha_core::Error> {
        let config = preset.config();
        let footprint = Footprint::new(&config)?;
        let active = preset.active_masks();
        let arcsec = |d: f32| shortest(d as f64 / ARCSEC);
        Ok(Self {
            mode: config.mode.name().to_string(),
            wfs: preset
                .wfs
                .iter()
                .enumerate()
                .map(|(g, w)| WfsSummary {
                    kind: match w.guide_star {
                        GuideStar::Natural => "natural",
                        GuideStar::Laser { .. } => "laser",
                    }
                    .to_string(),
                    height_m: match w.guide_star {
                        GuideStar::Natural => None,
                        GuideStar::Laser { height } => Some(decimal(height)),
                    },
                    subapertures: w.subapertures,
                    nodes_per_subaperture: w.nodes_per_subaperture,
                    nodes: w.nodes(),
                    direction_arcsec: [arcsec(w.direction[0]), arcsec(w.direction[1])],
                    noise_nm: decimal(w.noise_sigma),
                    active_subapertures: active[g].iter().map(|&a| u32::from(a)).sum(),
                })
                .collect(),
            layers: preset
                .layers
                .iter()
                .map(|l| LayerSummary {
                    height_m: decimal(l.height),
                    fraction: decimal(l.cn2_fraction),
                    size: l.size,
                    spacing_m: decimal(l.spacing),
                })
                .collect(),
            dms: preset
                .dms
                .iter()
                .map(|d| DmSummary { height_m: decimal(d.height), actuators: d.actuators, pitch_m: decimal(d.pitch) })
                .collect(),
            iterations: preset.solver.iterations,
            coefficients: config.coefficient_len(),
            slopes: config.slope_len(),
            commands: config.command_len(),
            footprint: FootprintSummary {
                plan_bytes: footprint.total(Class::Plan),
                state_bytes: footprint.total(Class::State),
                scratch_bytes: footprint.total(Class::Scratch),
                total_bytes: footprint.total_bytes(),
            },
        })
    }
}

/// The summary as pretty-printed JSON (ends with a newline).
pub fn to_json(summary: &Summary) -> String {
    let mut text = serde_json::to_string_pretty(summary).expect("a summary always serialises");
    text.push('\n');
    text
}

/// Why a run's figures are not measurements (see [`Summary::not_measured`]), or `None`.
fn not_measured(sim: &crate::sim::settings::Simulation, result: &RunResult, probes: &[ProbeRecord]) -> Option<String> {
    let averaged = result.probes.first().map_or(0, |p| p.count);
    if averaged == 0 {
        return Some(if result.steps_done < sim.steps {
            format!(
                "the run was interrupted after {} of {} steps, before the long exposure began (after the {} settling steps)",
                result.steps_done, sim.steps, sim.settle
            )
        } else {
            format!(
                "no evaluation fell after the {} settling steps (one every {} steps, {} steps)",
                sim.settle, sim.evaluate_every, sim.steps
            )
        });
    }
    let finite = probes.iter().all(|p| p.rms_nm.is_finite() && p.uncorrected_rms_nm.is_finite());
    (!finite).then(|| {
        format!(
            "the residual wavefront was not finite ({} of {} frames bad): the atmosphere or the mirrors overflowed",
            result.bad_frames, result.steps_done
        )
    })
}
