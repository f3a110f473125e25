//! Observing away from the zenith: a scenario's heights are ranges along the line of sight
//! and its r0 the line of sight's, so a scenario tabulated at the zenith (as site profiles
//! are) is observed at zenith angle `z` by scaling
//!
//! - every height by the airmass `X = 1 / cos z` (plane-parallel atmosphere): the true
//!   atmosphere's layers, the reconstructor's layers, the laser guide stars' ranges (the
//!   sodium layer stays at its altitude above the telescope, so its range grows) and the
//!   sodium layer's thickness;
//! - every r0 by `cos(z)^(3/5)` (the integrated C_n^2 grows as X, and r0 as its -3/5 power):
//!   the true atmosphere's and the reconstructor's prior's;
//!
//! and keeping the mirrors' conjugation ranges (an optical property of the instrument), the
//! wind speeds and the C_n^2 fractions. [`observe_at`] rescales from the angle the scenario
//! records (`simulation.zenith_angle_deg`) to another, so that scaling twice is scaling once.
//! (docs/simulation.md, "Zenith angle".)

use super::check::{SettingError, ZENITH_ANGLE};
use super::scenario::Scenario;
use fewha_core::config::GuideStar;

/// The airmass `1 / cos z` of zenith angle `z` (radians).
pub fn airmass(zenith_angle: f64) -> f64 {
    1.0 / zenith_angle.cos()
}

/// The scenario observed at `zenith_angle` (radians) instead of its own
/// `simulation.zenith_angle`: ranges by the ratio of the airmasses, r0 by the ratio of the
/// cosines to the 3/5 (see the module documentation). An angle out of [0, 70] deg is an
/// error naming `zenith_angle_deg`; the result is not checked otherwise (the layer grids may
/// no longer cover the footprints: [`super::check::check`] says so).
pub fn observe_at(scenario: &Scenario, zenith_angle: f64) -> Result<Scenario, SettingError> {
    let degrees = zenith_angle.to_degrees();
    if !(ZENITH_ANGLE.min..=ZENITH_ANGLE.max).contains(&degrees) {
        return Err(SettingError {
            field: "simulation.zenith_angle_deg".into(),
            reason: format!("is {degrees} deg; accepted: [{}, {}] deg", ZENITH_ANGLE.min, ZENITH_ANGLE.max),
        });
    }
    let from = scenario.simulation.zenith_angle;
    let range = airmass(zenith_angle) / airmass(from);
    let r0 = (zenith_angle.cos() / from.cos()).powf(0.6);
    let mut s = scenario.clone();
    s.simulation.zenith_angle = zenith_angle;
    let atmosphere = &mut s.simulation.atmosphere;
    atmosphere.r0 *= r0;
    for layer in &mut atmosphere.layers {
        layer.height *= range;
    }
    if let Some(spots) = &mut s.simulation.elongated_spots {
        spots.sodium_thickness *= range;
    }
    let p = &mut s.reconstructor;
    p.solver.r0 = (f64::from(p.solver.r0) * r0) as f32;
    for layer in &mut p.layers {
        layer.height = (f64::from(layer.height) * range) as f32;
    }
    for wfs in &mut p.wfs {
        if let GuideStar::Laser { height } = &mut wfs.guide_star {
            *height = (f64::from(*height) * range) as f32;
        }
        if let Some(e) = &mut wfs.elongation {
            e.sodium_thickness = (f64::from(e.sodium_thickness) * range) as f32;
        }
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::scenario;
    use approx::assert_relative_eq;

    /// At 30 deg: airmass 1.1547, heights and laser ranges times it, r0 times 0.9173, the
    /// mirrors, winds and fractions unchanged; 0 deg changes nothing; scaling twice is
    /// scaling once; out of range is refused by name.
    #[test]
    fn airmass_scaling() {
        let zenith = scenario("maory").expect("preset");
        let z = 30f64.to_radians();
        assert_relative_eq!(airmass(z), 2.0 / 3f64.sqrt(), max_relative = 1e-15);
        let at30 = observe_at(&zenith, z).expect("in range");
        assert_eq!(at30.simulation.zenith_angle, z);
        let x = airmass(z);
        let cos35 = z.cos().powf(0.6);
        assert_relative_eq!(cos35, 0.917_3, max_relative = 1e-4);
        assert_relative_eq!(
            at30.simulation.atmosphere.r0,
            zenith.simulation.atmosphere.r0 * cos35,
            max_relative = 1e-15
        );
        for (a, b) in at30.simulation.atmosphere.layers.iter().zip(&zenith.simulation.atmosphere.layers) {
            assert_relative_eq!(a.height, b.height * x, max_relative = 1e-15);
            assert_eq!((a.fraction, a.wind_speed, a.wind_direction), (b.fraction, b.wind_speed, b.wind_direction));
        }
        let (p, q) = (&at30.reconstructor, &zenith.reconstructor);
        assert_relative_eq!(p.solver.r0, q.solver.r0 * cos35 as f32, max_relative = 1e-6);
        for (a, b) in p.layers.iter().zip(&q.layers) {
            assert_relative_eq!(a.height, b.height * x as f32, max_relative = 1e-6);
        }
        let lasers = p.wfs.iter().zip(&q.wfs).filter_map(|(a, b)| match (a.guide_star, b.guide_star) {
            (GuideStar::Laser { height: a }, GuideStar::Laser { height: b }) => Some((a, b)),
            _ => None,
        });
        let mut count = 0;
        for (a, b) in lasers {
            assert_relative_eq!(a, b * x as f32, max_relative = 1e-6);
            count += 1;
        }
        assert!(count > 0, "the preset has laser guide stars");
        assert_eq!(p.dms, q.dms, "the mirrors' conjugation ranges stay");

        assert_eq!(observe_at(&zenith, 0.0).expect("in range"), zenith);
        let twice = observe_at(&observe_at(&zenith, 20f64.to_radians()).expect("in range"), z).expect("in range");
        assert_relative_eq!(twice.simulation.atmosphere.r0, at30.simulation.atmosphere.r0, max_relative = 1e-12);
        for (a, b) in twice.simulation.atmosphere.layers.iter().zip(&at30.simulation.atmosphere.layers) {
            assert_relative_eq!(a.height, b.height, max_relative = 1e-12);
        }
        let refused = observe_at(&zenith, 80f64.to_radians()).expect_err("beyond 70 deg");
        assert!(refused.to_string().starts_with("simulation.zenith_angle_deg: is 80"), "{refused}");
    }
}
