//! The PNG pictures of a run directory, drawn from the maps and series the library's
//! science files hold (`fewha_host::output::run_files`): `strehl_map.png` (with the guide
//! stars), `rms.png` (with the open-loop curve, the start of the averages and the settling
//! time), `residual_maps.png`, `mean_residual_maps.png`, `dm_surfaces.png`.

use crate::plots::{maps_png, rms_over_time_png, strehl_map_png, GuideStarMark, Panel, PlotError};
use fewha_core::config::GuideStar;
use fewha_host::files::{FileError, OutputDir};
use fewha_host::output::run_files::{nearest_to_axis, Maps};
use fewha_host::output::summary::Summary;
use fewha_host::presets::{Scenario, ARCSEC};
use fewha_host::sim::run::RunResult;

/// Why a picture could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// Its file.
    #[error(transparent)]
    File(#[from] FileError),
    /// The drawing.
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Draws the pictures of a run into `dir`; returns their names.
///
/// # Errors
///
/// The first picture that could not be drawn or written.
pub fn write_pictures(
    dir: &OutputDir,
    scenario: &Scenario,
    result: &RunResult,
    summary: &Summary,
    maps: &Maps,
) -> Result<Vec<&'static str>, PictureError> {
    let sim = &scenario.simulation;
    let context = format!(
        "{} steps, r0 {:.4} m, seed {}, {:.2} um",
        summary.steps_done, sim.atmosphere.r0, sim.seed, summary.wavelength_um
    );
    let arcsec: Vec<[f64; 2]> = summary.probes.iter().map(|p| p.direction_arcsec).collect();
    let strehl: Vec<f64> = summary.probes.iter().map(|p| p.strehl).collect();
    let stars: Vec<GuideStarMark> = scenario
        .reconstructor
        .wfs
        .iter()
        .map(|w| GuideStarMark {
            direction_arcsec: [w.direction[0] as f64 / ARCSEC, w.direction[1] as f64 / ARCSEC],
            laser: matches!(w.guide_star, GuideStar::Laser { .. }),
        })
        .collect();
    let title = format!("{}: Strehl ({context})", summary.scenario);
    dir.write("strehl_map.png", &strehl_map_png(&arcsec, &strehl, &title, &stars)?)?;

    let probes = result.rms_series.first().map_or(0, Vec::len).max(1) as f64;
    let mean = |series: &[Vec<f64>]| -> Vec<f64> { series.iter().map(|v| v.iter().sum::<f64>() / probes).collect() };
    let centre = nearest_to_axis(&sim.probes);
    let on_axis: Vec<f64> = result.rms_series.iter().map(|v| v.get(centre).copied().unwrap_or(f64::NAN)).collect();
    let mut markers = vec![("averages start", sim.settle as f64 / sim.loop_rate)];
    if let Some(t) = summary.settling_time_s {
        markers.push(("settled", t));
    }
    let plot = rms_over_time_png(
        &result.times,
        &[
            ("field mean", mean(&result.rms_series)),
            ("closest to axis", on_axis),
            ("uncorrected, field mean", mean(&result.open_rms_series)),
        ],
        &format!(
            "{}: residual RMS ({} steps, r0 {:.4} m, seed {})",
            summary.scenario, summary.steps_done, sim.atmosphere.r0, sim.seed
        ),
        &markers,
    )?;
    dir.write("rms.png", &plot)?;

    let mut names = vec!["strehl_map.png", "rms.png"];
    let n = sim.pupil_samples;
    let label = |p: usize| {
        let d = sim.probes[p];
        format!("({:.0}\", {:.0}\")", d[0] / ARCSEC, d[1] / ARCSEC)
    };
    // The residual maps are nm of optical path (achromatic: no wavelength), the pupil as the
    // panels show it, the telescope's diameter across.
    let diameter = scenario.reconstructor.telescope.diameter;
    let maps_context = format!("{} steps, r0 {:.4} m, seed {}", summary.steps_done, sim.atmosphere.r0, sim.seed);
    for (file, set, what) in [
        ("residual_maps.png", &maps.last, "residual wavefront at the last evaluation"),
        ("mean_residual_maps.png", &maps.mean, "long-exposure mean residual wavefront"),
    ] {
        if set.is_empty() {
            continue;
        }
        // As on the sky: rows from the top (largest y), x increasing along a row.
        let mut order: Vec<usize> = (0..set.len()).collect();
        order.sort_by(|&a, &b| {
            sim.probes[b][1].total_cmp(&sim.probes[a][1]).then(sim.probes[a][0].total_cmp(&sim.probes[b][0]))
        });
        let panels: Vec<Panel<'_>> = order
            .iter()
            .map(|&p| Panel { label: format!("{}  D = {diameter} m", label(p)), values: &set[p], side: n })
            .collect();
        let title = format!("{}: {what}, nm of OPD ({maps_context})", summary.scenario);
        dir.write(file, &maps_png(&panels, &title, "nm OPD")?)?;
        names.push(file);
    }
    let panels: Vec<Panel<'_>> = scenario
        .reconstructor
        .dms
        .iter()
        .zip(&maps.mirrors)
        .enumerate()
        .map(|(m, (dm, (na, v)))| Panel { label: format!("DM{} at {:.0} m", m + 1, dm.height), values: v, side: *na })
        .collect();
    if !panels.is_empty() {
        let title = format!(
            "{}: mirror commands at the end, nm of wavefront OPD ({} steps)",
            summary.scenario, summary.steps_done
        );
        dir.write("dm_surfaces.png", &maps_png(&panels, &title, "nm OPD")?)?;
        names.push("dm_surfaces.png");
    }
    Ok(names)
}
