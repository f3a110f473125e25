//! Validation of a scenario's simulation settings, before any work: every value in its
//! range, and the geometry between them (a turbulence layer above a laser guide star, probes
//! far outside any field, a run longer than its screens can be made for). Errors name the
//! scenario file's key, in the style of the core's (`simulation.atmosphere.r0: must be
//! positive and finite`); the reconstructor's own part is the core's `Config::validate`.
//!
//! The bounds beyond plain validity (wind speed, probe angle, pupil sampling, loop rate,
//! run length) keep every allocation of a run finite and far from the machine's limits; they
//! are generous for any telescope simulated here.

use super::settings::Simulation;
use crate::presets::{Scenario, ARCSEC};
use fewha_core::GuideStar;

/// Fastest wind accepted, m/s (jet-stream peaks are about 100 m/s).
pub const MAX_WIND_SPEED: f64 = 200.0;
/// Farthest probe from the axis, radians (30 arcmin).
pub const MAX_PROBE_ANGLE: f64 = 1800.0 * ARCSEC;
/// Pupil samples across the diameter accepted.
pub const PUPIL_SAMPLES: core::ops::RangeInclusive<usize> = 8..=4096;
/// Sensor samples per subaperture side accepted.
pub const WFS_OVERSAMPLING: core::ops::RangeInclusive<usize> = 1..=64;
/// Fastest loop accepted, Hz.
pub const MAX_LOOP_RATE: f64 = 100_000.0;
/// Longest run accepted, steps.
pub const MAX_STEPS: usize = 100_000_000;
/// Largest LGS up-link jitter accepted, radians (10 arcsec RMS).
pub const MAX_JITTER: f64 = 10.0 * ARCSEC;

/// A simulation setting out of range: the scenario key and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct SettingError {
    /// The key, as in the scenario file (`simulation.atmosphere.layers[2].wind_speed`).
    pub field: String,
    /// What is wrong, and what is accepted.
    pub reason: String,
}

fn error(field: impl Into<String>, reason: impl Into<String>) -> SettingError {
    SettingError { field: field.into(), reason: reason.into() }
}

fn positive(value: f64, field: &str) -> Result<(), SettingError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(error(field, format!("must be positive and finite (is {value})")))
    }
}

fn non_negative(value: f64, field: &str) -> Result<(), SettingError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(error(field, format!("must be zero or positive and finite (is {value})")))
    }
}

fn at_most(value: f64, limit: f64, unit: &str, field: &str) -> Result<(), SettingError> {
    if value <= limit {
        Ok(())
    } else {
        Err(error(field, format!("is {value} {unit}; at most {limit} {unit} is accepted")))
    }
}

fn within(value: usize, range: &core::ops::RangeInclusive<usize>, what: &str, field: &str) -> Result<(), SettingError> {
    if range.contains(&value) {
        Ok(())
    } else {
        Err(error(field, format!("is {value}; {} to {} {what} are accepted", range.start(), range.end())))
    }
}

/// Checks the simulation settings of `scenario` against themselves and its reconstructor's
/// geometry; the first problem is returned.
pub fn check(scenario: &Scenario) -> Result<(), SettingError> {
    let sim = &scenario.simulation;
    check_atmosphere(scenario)?;
    check_loop(sim)?;
    check_evaluation(sim)?;
    check_sensors(sim)
}

fn check_atmosphere(scenario: &Scenario) -> Result<(), SettingError> {
    let atmosphere = &scenario.simulation.atmosphere;
    positive(atmosphere.r0, "simulation.atmosphere.r0")?;
    positive(atmosphere.outer_scale, "simulation.atmosphere.outer_scale")?;
    if atmosphere.layers.is_empty() {
        return Err(error("simulation.atmosphere.layers", "needs at least one layer"));
    }
    let lowest_laser = scenario
        .reconstructor
        .wfs
        .iter()
        .filter_map(|w| match w.guide_star {
            GuideStar::Laser { height } => Some(height as f64),
            _ => None,
        })
        .fold(f64::INFINITY, f64::min);
    let mut total = 0.0;
    for (i, layer) in atmosphere.layers.iter().enumerate() {
        let key = |name: &str| format!("simulation.atmosphere.layers[{}].{name}", i + 1);
        non_negative(layer.height, &key("height"))?;
        if layer.height >= lowest_laser {
            return Err(error(
                key("height"),
                format!(
                    "{} m is at or above the laser guide stars ({} m): their light never crosses it",
                    layer.height, lowest_laser
                ),
            ));
        }
        non_negative(layer.fraction, &key("fraction"))?;
        non_negative(layer.wind_speed, &key("wind_speed"))?;
        at_most(layer.wind_speed, MAX_WIND_SPEED, "m/s", &key("wind_speed"))?;
        if !layer.wind_direction.is_finite() {
            return Err(error(key("wind_direction_deg"), "must be finite"));
        }
        total += layer.fraction;
    }
    if !(total > 0.0 && total.is_finite()) {
        return Err(error("simulation.atmosphere.layers", "the fractions must not all be zero"));
    }
    Ok(())
}

fn check_loop(sim: &Simulation) -> Result<(), SettingError> {
    positive(sim.loop_rate, "simulation.loop_rate")?;
    at_most(sim.loop_rate, MAX_LOOP_RATE, "Hz", "simulation.loop_rate")?;
    if sim.steps == 0 {
        return Err(error("simulation.steps", "must be at least 1"));
    }
    if sim.steps > MAX_STEPS {
        return Err(error("simulation.steps", format!("is {}; at most {MAX_STEPS} are accepted", sim.steps)));
    }
    if sim.settle >= sim.steps {
        return Err(error(
            "simulation.settle",
            format!("{} settling steps leave none of the {} steps to evaluate", sim.settle, sim.steps),
        ));
    }
    if sim.evaluate_every == 0 {
        return Err(error("simulation.evaluate_every", "must be at least 1"));
    }
    Ok(())
}

fn check_evaluation(sim: &Simulation) -> Result<(), SettingError> {
    let key = if sim.wavelengths.len() == 1 { "simulation.wavelength_um" } else { "simulation.wavelengths_um" };
    if sim.wavelengths.is_empty() || sim.wavelengths.len() > super::settings::MAX_WAVELENGTHS {
        return Err(error(key, format!("must hold 1 to {} wavelengths", super::settings::MAX_WAVELENGTHS)));
    }
    for &w in &sim.wavelengths {
        positive(w, key)?;
    }
    if sim.probes.is_empty() {
        return Err(error("simulation.probes_arcsec", "needs at least one probe direction"));
    }
    for (i, probe) in sim.probes.iter().enumerate() {
        let field = format!("simulation.probes_arcsec[{}]", i + 1);
        if !probe.iter().all(|v| v.is_finite()) {
            return Err(error(field, "must be finite"));
        }
        let angle = (probe[0] * probe[0] + probe[1] * probe[1]).sqrt();
        at_most(angle / ARCSEC, MAX_PROBE_ANGLE / ARCSEC, "arcsec from the axis", &field)?;
    }
    within(sim.pupil_samples, &PUPIL_SAMPLES, "samples across the pupil", "simulation.pupil_samples")?;
    Ok(())
}

fn check_sensors(sim: &Simulation) -> Result<(), SettingError> {
    within(sim.wfs_oversampling, &WFS_OVERSAMPLING, "samples per subaperture side", "simulation.wfs_oversampling")?;
    non_negative(sim.lgs_jitter, "simulation.lgs_jitter_arcsec")?;
    at_most(sim.lgs_jitter / ARCSEC, MAX_JITTER / ARCSEC, "arcsec", "simulation.lgs_jitter_arcsec")?;
    if let Some(spots) = &sim.elongated_spots {
        non_negative(spots.launch_radius, "simulation.elongated_spots.launch_radius")?;
        non_negative(spots.sodium_thickness, "simulation.elongated_spots.sodium_thickness")?;
        positive(spots.spot_size, "simulation.elongated_spots.spot_size_arcsec")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::scenario;

    fn maory() -> Scenario {
        scenario("maory").expect("preset")
    }

    /// Every built-in scenario passes.
    #[test]
    fn presets_pass() {
        for (name, _) in crate::presets::SCENARIOS {
            let s = scenario(name).expect("preset");
            assert_eq!(check(&s), Ok(()), "{name}");
        }
    }

    /// The values the issue found panicking, aborting or giving wrong results are named
    /// errors.
    #[test]
    fn bad_values_are_named_errors() {
        type Mutation = Box<dyn Fn(&mut Scenario)>;
        let cases: Vec<(&str, Mutation)> = vec![
            ("simulation.atmosphere.r0", Box::new(|s| s.simulation.atmosphere.r0 = -0.1)),
            ("simulation.atmosphere.r0", Box::new(|s| s.simulation.atmosphere.r0 = f64::NAN)),
            ("simulation.atmosphere.outer_scale", Box::new(|s| s.simulation.atmosphere.outer_scale = 0.0)),
            ("simulation.loop_rate", Box::new(|s| s.simulation.loop_rate = 0.0)),
            ("simulation.wfs_oversampling", Box::new(|s| s.simulation.wfs_oversampling = 0)),
            (
                "simulation.atmosphere.layers[1].wind_speed",
                Box::new(|s| s.simulation.atmosphere.layers[0].wind_speed = f64::NAN),
            ),
            (
                "simulation.atmosphere.layers[2].wind_speed",
                Box::new(|s| s.simulation.atmosphere.layers[1].wind_speed = 1e12),
            ),
            (
                "simulation.atmosphere.layers[1].wind_direction_deg",
                Box::new(|s| s.simulation.atmosphere.layers[0].wind_direction = f64::NAN),
            ),
            (
                "simulation.atmosphere.layers[3].height",
                Box::new(|s| s.simulation.atmosphere.layers[2].height = 95_000.0),
            ),
            ("simulation.probes_arcsec[1]", Box::new(|s| s.simulation.probes[0] = [1e6 * ARCSEC, 0.0])),
            ("simulation.pupil_samples", Box::new(|s| s.simulation.pupil_samples = 0)),
            ("simulation.pupil_samples", Box::new(|s| s.simulation.pupil_samples = 100_000)),
            ("simulation.wavelength_um", Box::new(|s| s.simulation.wavelengths = vec![0.0])),
            ("simulation.wavelength_um", Box::new(|s| s.simulation.wavelengths = vec![-2.2e-6])),
            ("simulation.wavelength_um", Box::new(|s| s.simulation.wavelengths = vec![f64::NAN])),
            ("simulation.lgs_jitter_arcsec", Box::new(|s| s.simulation.lgs_jitter = f64::NAN)),
            ("simulation.lgs_jitter_arcsec", Box::new(|s| s.simulation.lgs_jitter = -1e-7)),
            ("simulation.evaluate_every", Box::new(|s| s.simulation.evaluate_every = 0)),
            ("simulation.steps", Box::new(|s| s.simulation.steps = usize::MAX)),
            ("simulation.settle", Box::new(|s| s.simulation.settle = s.simulation.steps)),
        ];
        for (field, mutate) in cases {
            let mut s = maory();
            mutate(&mut s);
            let e = check(&s).expect_err(field);
            assert_eq!(e.field, field, "{e}");
        }
    }
}
