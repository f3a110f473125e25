//! The science files of a run directory, beside `summary.json`, `scenario.toml` and the
//! telemetry (docs/simulation.md, "What a run directory holds"):
//!
//! - `psf.fits` (with the scenario's `psf = true`): per evaluation wavelength the corrected
//!   and the uncorrected long-exposure PSFs per probe, the diffraction limit, and the
//!   encircled-energy curves; unit-sum images with sky-offset WCS;
//! - `maps.fits`: the residual phase per probe at the last evaluation and its long-exposure
//!   mean (pupil WCS in metres), each mirror's last shape as a 2-D `DMn` image (WCS in metres
//!   at its conjugate height), each sensor's active-subaperture mask `WFSn` with its geometry;
//! - `strehl.fits`: per wavelength the instantaneous and the long-exposure Strehl series per
//!   probe, and the corrected and uncorrected RMS series;
//!
//! The PNG pictures drawn from the same [`Maps`] are the `fewha` CLI's (fewha-cli's
//! `pictures` module): this library writes data, not pictures.
//!
//! Every FITS file starts with the run's provenance cards, and every HDU carries `DATASUM`
//! and `CHECKSUM`.

use crate::files::fits::{write_file, Card, ImageHdu};
use crate::files::{FileError, OutputDir};
use crate::presets::{Scenario, ARCSEC};
use crate::sim::evaluation::strehl;
use crate::sim::psf::{Psf, EE_RADII};
use crate::sim::pupil::PupilGrid;
use crate::sim::run::RunResult;
use fewha_core::config::GuideStar;

/// Why the science files could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RunFilesError {
    /// A FITS file.
    #[error(transparent)]
    File(#[from] FileError),
}

/// The five cards of one linear WCS axis (FITS axis `axis`, from 1).
fn axis(axis: usize, ctype: &str, unit: &str, reference_pixel: f64, value: f64, step: f64, what: &str) -> [Card; 5] {
    [
        Card::new(&format!("CTYPE{axis}"), ctype, what),
        Card::new(&format!("CUNIT{axis}"), unit, ""),
        Card::new(&format!("CRPIX{axis}"), reference_pixel, "reference pixel (from 1)"),
        Card::new(&format!("CRVAL{axis}"), value, "coordinate at the reference pixel"),
        Card::new(&format!("CDELT{axis}"), step, "coordinate step per pixel"),
    ]
}

fn with_cards<'a>(mut hdu: ImageHdu<'a>, cards: impl IntoIterator<Item = Card>) -> ImageHdu<'a> {
    for c in cards {
        hdu = hdu.card(c);
    }
    hdu
}

/// Probe direction cards (`PRBnX`, `PRBnY`, arcsec), for up to 9999 probes.
fn probe_cards(probes: &[[f64; 2]]) -> Vec<Card> {
    let mut cards = vec![Card::new("NPROBE", probes.len(), "probe directions")];
    if probes.len() <= 9999 {
        for (k, p) in probes.iter().enumerate() {
            cards.push(Card::new(&format!("PRB{}X", k + 1), p[0] / ARCSEC, "[arcsec] probe direction x"));
            cards.push(Card::new(&format!("PRB{}Y", k + 1), p[1] / ARCSEC, "[arcsec] probe direction y"));
        }
    }
    cards
}

/// Writes the science files of `result` into `dir`; returns their names and the maps they
/// hold (for pictures of them).
///
/// # Errors
///
/// The first file that could not be written.
pub fn write(
    dir: &OutputDir,
    scenario: &Scenario,
    result: &RunResult,
    provenance: &[Card],
) -> Result<(Vec<&'static str>, Maps), RunFilesError> {
    let grid = scenario.evaluation_grid();
    let mut names = Vec::new();
    if !result.psfs.is_empty() {
        write_psfs(dir, scenario, result, provenance)?;
        names.push("psf.fits");
    }
    let maps = Maps::of(scenario, result, &grid);
    write_maps(dir, scenario, &maps, &grid, provenance)?;
    names.push("maps.fits");
    write_series(dir, scenario, result, provenance)?;
    names.push("strehl.fits");
    Ok((names, maps))
}

/// An image extension's name, pixels, shape and cards, held until the file is written.
type OwnedHdu = (String, Vec<f32>, Vec<usize>, Vec<Card>);

fn write_psfs(
    dir: &OutputDir,
    scenario: &Scenario,
    result: &RunResult,
    provenance: &[Card],
) -> Result<(), RunFilesError> {
    let probes = &scenario.simulation.probes;
    let mut buffers: Vec<OwnedHdu> = Vec::new();
    for (k, set) in result.psfs.iter().enumerate() {
        let n = set.diffraction.size();
        let pixel = set.diffraction.pixel_radians() / ARCSEC;
        let wcs = |cube: bool| {
            let mut cards = vec![
                Card::new("WAVELEN", set.wavelength(), "[m] wavelength"),
                Card::new("PIXSCALE", pixel, "[arcsec] pixel size, lambda / (2 D)"),
                Card::new("DLPEAK", set.diffraction.diffraction_peak(), "peak of the diffraction-limited image"),
            ];
            cards.extend(axis(1, "XOFFSET", "arcsec", (n / 2 + 1) as f64, 0.0, pixel, "sky offset x from the probe"));
            cards.extend(axis(2, "YOFFSET", "arcsec", (n / 2 + 1) as f64, 0.0, pixel, "sky offset y from the probe"));
            if cube {
                cards.extend(axis(3, "PROBE", "", 1.0, 1.0, 1.0, "probe index (from 1, PRBnX/Y)"));
                cards.extend(probe_cards(probes));
            }
            cards.push(Card::comment("Unit-sum images (fraction of the light per pixel); Strehl = peak / DLPEAK."));
            cards
        };
        let cube = |psfs: &[Psf]| psfs.iter().flat_map(|p| p.image()).collect::<Vec<f32>>();
        let shape = vec![probes.len(), n, n];
        let strehls = |psfs: &[Psf]| -> Vec<Card> {
            psfs.iter()
                .enumerate()
                .take(9999)
                .map(|(i, p)| Card::new(&format!("STREHL{}", i + 1), p.strehl(), "peak / DLPEAK of probe i"))
                .collect()
        };
        let mut corrected = wcs(true);
        corrected.extend(strehls(&set.corrected));
        corrected.push(Card::comment("Corrected long exposure per probe."));
        buffers.push((format!("PSF{}", k + 1), cube(&set.corrected), shape.clone(), corrected));
        let mut open = wcs(true);
        open.extend(strehls(&set.open));
        open.push(Card::comment("Uncorrected (open-loop, the atmosphere alone) long exposure per probe."));
        buffers.push((format!("OPENPSF{}", k + 1), cube(&set.open), shape, open));
        let mut limit = wcs(false);
        limit.push(Card::comment("The diffraction limit of the pupil (a flat wavefront)."));
        buffers.push((format!("DLPSF{}", k + 1), set.diffraction.image(), vec![n, n], limit));
        for (name, psfs) in [("EE", &set.corrected), ("OPENEE", &set.open)] {
            let curves: Vec<f32> =
                psfs.iter().flat_map(|p| p.figures().encircled.into_iter().map(|v| v as f32)).collect();
            let mut cards: Vec<Card> = EE_RADII
                .iter()
                .enumerate()
                .map(|(i, r)| Card::new(&format!("EERAD{}", i + 1), r * pixel, "[arcsec] radius of column i"))
                .collect();
            cards.push(Card::new("WAVELEN", set.wavelength(), "[m] wavelength"));
            cards.extend(axis(2, "PROBE", "", 1.0, 1.0, 1.0, "probe index (from 1)"));
            cards.push(Card::comment("Encircled energy about the probe direction within EERADi (axis 1)."));
            buffers.push((format!("{name}{}", k + 1), curves, vec![probes.len(), EE_RADII.len()], cards));
        }
    }
    let hdus: Vec<ImageHdu<'_>> = buffers
        .iter()
        .map(|(name, data, shape, cards)| with_cards(ImageHdu::f32(name, shape, data), cards.iter().cloned()))
        .collect();
    let mut primary = provenance.to_vec();
    primary.push(Card::new("NWAVE", result.psfs.len(), "wavelengths: PSFk, OPENPSFk, DLPSFk, EEk, OPENEEk"));
    write_file(dir, "psf.fits", &primary, &hdus)?;
    Ok(())
}

/// The 2-D maps of a run: residual phases and mirror surfaces.
pub struct Maps {
    /// Last residual per probe, piston removed, NaN outside the pupil.
    pub last: Vec<Vec<f32>>,
    /// Long-exposure mean residual per probe, the same way.
    pub mean: Vec<Vec<f32>>,
    /// Per mirror the last commands as an `na x na` image.
    pub mirrors: Vec<(usize, Vec<f32>)>,
}

impl Maps {
    fn of(scenario: &Scenario, result: &RunResult, grid: &PupilGrid) -> Self {
        let piston_removed = |wave: &Vec<f32>| -> Vec<f32> {
            let mean = grid.mean_inside(wave);
            wave.iter().zip(&grid.mask).map(|(v, m)| if *m { (*v as f64 - mean) as f32 } else { f32::NAN }).collect()
        };
        let mut offset = 0;
        let mirrors = scenario
            .reconstructor
            .dms
            .iter()
            .map(|dm| {
                let len = dm.len();
                let values =
                    result.last_commands.get(offset..offset + len).map_or(vec![f32::NAN; len], <[f32]>::to_vec);
                offset += len;
                (dm.actuators as usize, values)
            })
            .collect();
        Self {
            last: result.last_residuals.iter().map(piston_removed).collect(),
            mean: result.mean_residuals.iter().map(piston_removed).collect(),
            mirrors,
        }
    }
}

fn write_maps(
    dir: &OutputDir,
    scenario: &Scenario,
    maps: &Maps,
    grid: &PupilGrid,
    provenance: &[Card],
) -> Result<(), RunFilesError> {
    let probes = &scenario.simulation.probes;
    let n = grid.n;
    let last: Vec<f32> = maps.last.iter().flatten().copied().collect();
    let mean: Vec<f32> = maps.mean.iter().flatten().copied().collect();
    let pupil_wcs = || {
        let mut cards = Vec::new();
        cards.extend(axis(1, "PUPILX", "m", 1.0, grid.origin, grid.step, "pupil x (telescope axis at 0)"));
        cards.extend(axis(2, "PUPILY", "m", 1.0, grid.origin, grid.step, "pupil y"));
        cards.extend(axis(3, "PROBE", "", 1.0, 1.0, 1.0, "probe index (from 1, PRBnX/Y)"));
        cards.extend(probe_cards(probes));
        cards
    };
    let mut hdus = Vec::new();
    if !last.is_empty() {
        let mut cards = pupil_wcs();
        cards.push(Card::comment("Residual wavefront (piston removed) at the last evaluation; NaN outside the pupil."));
        hdus.push(with_cards(ImageHdu::f32("RESIDUAL", &[probes.len(), n, n], &last).unit("nm"), cards));
        let mut cards = pupil_wcs();
        cards.push(Card::comment("Long-exposure mean residual (after the settling time), piston removed."));
        hdus.push(with_cards(ImageHdu::f32("MEANRES", &[probes.len(), n, n], &mean).unit("nm"), cards));
    }
    for (m, (dm, (na, values))) in scenario.reconstructor.dms.iter().zip(&maps.mirrors).enumerate() {
        let pitch = dm.pitch as f64;
        let first = -(*na as f64 - 1.0) / 2.0 * pitch;
        let mut cards = vec![
            Card::new("HEIGHT", dm.height as f64, "[m] conjugate height"),
            Card::new("PITCH", pitch, "[m] actuator pitch"),
            Card::new("NACT", *na, "actuators across"),
        ];
        cards.extend(axis(1, "DMX", "m", 1.0, first, pitch, "actuator x at the conjugate height"));
        cards.extend(axis(2, "DMY", "m", 1.0, first, pitch, "actuator y"));
        cards.push(Card::comment("Commands at the end: nm of wavefront OPD (the surface moves half)."));
        hdus.push(with_cards(ImageHdu::f32(&format!("DM{}", m + 1), &[*na, *na], values).unit("nm"), cards));
    }
    let masks: Vec<Vec<i32>> =
        scenario.reconstructor.active_masks().iter().map(|m| m.iter().map(|&a| i32::from(a != 0)).collect()).collect();
    let diameter = scenario.reconstructor.telescope.diameter as f64;
    for (g, (w, mask)) in scenario.reconstructor.wfs.iter().zip(&masks).enumerate() {
        let ns = w.subapertures as usize;
        let size = diameter / ns as f64;
        let mut cards = vec![
            Card::new("KIND", if matches!(w.guide_star, GuideStar::Laser { .. }) { "laser" } else { "natural" }, ""),
            Card::new("DIRX", w.direction[0] as f64 / ARCSEC, "[arcsec] guide star direction x"),
            Card::new("DIRY", w.direction[1] as f64 / ARCSEC, "[arcsec] guide star direction y"),
            Card::new("NSUB", ns, "subapertures across"),
            Card::new("SUBAP", size, "[m] subaperture side"),
            Card::new("NOISE", w.noise_sigma as f64, "[nm] slope noise sigma"),
        ];
        if let GuideStar::Laser { height } = w.guide_star {
            cards.push(Card::new("LGSHGT", height as f64, "[m] laser spot height"));
        }
        cards.extend(axis(1, "SUBX", "m", 1.0, -diameter / 2.0 + size / 2.0, size, "subaperture centre x"));
        cards.extend(axis(2, "SUBY", "m", 1.0, -diameter / 2.0 + size / 2.0, size, "subaperture centre y"));
        cards.push(Card::comment("1: the reconstructor uses the subaperture's slopes."));
        if mask.len() == ns * ns {
            hdus.push(with_cards(ImageHdu::i32(&format!("WFS{}", g + 1), &[ns, ns], mask), cards));
        }
    }
    let mut primary = provenance.to_vec();
    primary.push(Card::new("NDM", maps.mirrors.len(), "mirrors: DMn"));
    primary.push(Card::new("NWFS", masks.len(), "sensors: WFSn (active-subaperture masks)"));
    write_file(dir, "maps.fits", &primary, &hdus)?;
    Ok(())
}

/// Instantaneous and long-exposure Strehl series (per wavelength, evaluation, probe): the
/// long exposure is the running mean of the instantaneous values from the settling time on
/// (NaN before).
pub fn strehl_series(scenario: &Scenario, result: &RunResult) -> (Vec<f32>, Vec<f32>) {
    let sim = &scenario.simulation;
    let (mut short, mut long) = (Vec::new(), Vec::new());
    for &w in &sim.wavelengths {
        let mut sums = vec![0.0f64; sim.probes.len()];
        let mut count = 0usize;
        for (e, rms) in result.rms_series.iter().enumerate() {
            let settled = result.settled(e);
            if settled {
                count += 1;
            }
            for (p, r) in rms.iter().enumerate() {
                let s = strehl(*r, w);
                short.push(s as f32);
                if settled {
                    sums[p] += s;
                }
                long.push(if settled { (sums[p] / count as f64) as f32 } else { f32::NAN });
            }
        }
    }
    (short, long)
}

fn write_series(
    dir: &OutputDir,
    scenario: &Scenario,
    result: &RunResult,
    provenance: &[Card],
) -> Result<(), RunFilesError> {
    let sim = &scenario.simulation;
    let (e, p, w) = (result.times.len(), sim.probes.len(), sim.wavelengths.len());
    let (short, long) = strehl_series(scenario, result);
    let times: Vec<f64> = result.times.clone();
    let rms: Vec<f32> = result.rms_series.iter().flatten().map(|v| *v as f32).collect();
    let open: Vec<f32> = result.open_rms_series.iter().flatten().map(|v| *v as f32).collect();
    let step = sim.evaluate_every.max(1) as f64 / sim.loop_rate;
    let axes = |cube: bool| {
        let mut cards = Vec::new();
        cards.extend(axis(1, "PROBE", "", 1.0, 1.0, 1.0, "probe index (from 1, PRBnX/Y)"));
        cards.extend(axis(2, "TIME", "s", 1.0, times.first().copied().unwrap_or(0.0), step, "time of the evaluation"));
        if cube {
            cards.extend(axis(3, "WAVEIDX", "", 1.0, 1.0, 1.0, "wavelength index (from 1, WAVEn)"));
            for (k, wl) in sim.wavelengths.iter().enumerate() {
                cards.push(Card::new(&format!("WAVE{}", k + 1), *wl, "[m] wavelength k"));
            }
        }
        cards.extend(probe_cards(&sim.probes));
        cards
    };
    let mut hdus = Vec::new();
    let mut c = axes(true);
    c.push(Card::comment("Instantaneous Strehl (extended Marechal of the piston-removed RMS)."));
    hdus.push(with_cards(ImageHdu::f32("SHORT", &[w, e, p], &short), c));
    let mut c = axes(true);
    c.push(Card::new("SETTLE", sim.settle, "steps before the long exposure starts"));
    c.push(Card::comment("Long-exposure Strehl: the running mean of SHORT from the settling time (NaN before)."));
    hdus.push(with_cards(ImageHdu::f32("LONG", &[w, e, p], &long), c));
    let mut c = axes(false);
    c.push(Card::comment("Corrected piston-removed RMS per evaluation."));
    hdus.push(with_cards(ImageHdu::f32("RMS", &[e, p], &rms).unit("nm"), c));
    let mut c = axes(false);
    c.push(Card::comment("Uncorrected (the atmosphere alone) piston-removed RMS per evaluation."));
    hdus.push(with_cards(ImageHdu::f32("OPENRMS", &[e, p], &open).unit("nm"), c));
    hdus.push(
        ImageHdu::f64("TIMES", &[e], &times)
            .unit("s")
            .card(Card::comment("The time of each evaluation (step / loop rate).")),
    );
    write_file(dir, "strehl.fits", provenance, &hdus)?;
    Ok(())
}

/// The probe closest to the axis.
pub fn nearest_to_axis(probes: &[[f64; 2]]) -> usize {
    let r = |p: &[f64; 2]| p[0] * p[0] + p[1] * p[1];
    (0..probes.len()).min_by(|&a, &b| r(&probes[a]).total_cmp(&r(&probes[b]))).unwrap_or(0)
}
