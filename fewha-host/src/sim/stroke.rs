//! The mirrors' stroke over a run: per mirror, the largest peak-to-valley of its actuators'
//! pushes and the largest difference between neighbouring actuators (along a row or a
//! column) that any step asked for, and the steps that asked more than the scenario's limits
//! (`simulation.mirror_stroke_um`, `simulation.inter_actuator_stroke_um`, both of the
//! mechanical surface, docs/simulation.md "Mirror stroke").
//!
//! The pushes are the drive the simulated mirrors get (the reconstructor's bilinear commands,
//! or their least-squares drive of Gaussian mirrors), in nanometres of wavefront OPD: a
//! mirror's surface moves half of that, in reflection.

use fewha_core::config::Dm;

/// What one mirror was asked for over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MirrorStroke {
    /// The largest peak-to-valley of the actuators' pushes in one step, nm of surface.
    pub peak_to_valley_nm: f64,
    /// The largest difference between two neighbouring actuators in one step, nm of surface.
    pub inter_actuator_nm: f64,
    /// Steps whose peak-to-valley exceeded the stroke limit.
    pub steps_beyond_stroke: usize,
    /// Steps whose largest neighbour difference exceeded the inter-actuator limit.
    pub steps_beyond_inter_actuator: usize,
}

/// The limits, nm of surface (`None`: no limit).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StrokeLimits {
    /// Peak to valley of one mirror's surface.
    pub peak_to_valley_nm: Option<f64>,
    /// Between neighbouring actuators.
    pub inter_actuator_nm: Option<f64>,
}

/// One [`MirrorStroke`] per mirror, in configuration order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StrokeRecord {
    /// Per mirror.
    pub mirrors: Vec<MirrorStroke>,
    /// Steps recorded.
    pub steps: usize,
}

impl StrokeRecord {
    /// Nothing recorded yet, for `mirrors` mirrors.
    pub fn new(mirrors: usize) -> Self {
        Self { mirrors: vec![MirrorStroke::default(); mirrors], steps: 0 }
    }

    /// Records one step's `drive` (every mirror's pushes, nm of OPD, in configuration order).
    /// A push that is not finite counts as beyond every limit (a NaN has no stroke, and a
    /// mirror asked for it is not within its range).
    pub fn record(&mut self, dms: &[Dm], drive: &[f32], limits: StrokeLimits) {
        self.mirrors.resize(dms.len(), MirrorStroke::default());
        let mut offset = 0;
        for (dm, stroke) in dms.iter().zip(&mut self.mirrors) {
            let n = dm.actuators as usize;
            let Some(pushes) = drive.get(offset..offset + n * n) else { break };
            offset += n * n;
            let (pv, neighbours) = step_stroke(pushes, n);
            // Surface: half the wavefront.
            let (pv, neighbours) = (pv / 2.0, neighbours / 2.0);
            stroke.peak_to_valley_nm = stroke.peak_to_valley_nm.max(pv);
            stroke.inter_actuator_nm = stroke.inter_actuator_nm.max(neighbours);
            let beyond = |v: f64, limit: Option<f64>| limit.is_some_and(|l| v.is_nan() || v > l);
            stroke.steps_beyond_stroke += usize::from(beyond(pv, limits.peak_to_valley_nm));
            stroke.steps_beyond_inter_actuator += usize::from(beyond(neighbours, limits.inter_actuator_nm));
        }
        self.steps += 1;
    }
}

/// Peak to valley and the largest neighbour difference of one `n x n` grid of pushes; NaN
/// when a push is not finite.
fn step_stroke(pushes: &[f32], n: usize) -> (f64, f64) {
    if pushes.iter().any(|v| !v.is_finite()) {
        return (f64::NAN, f64::NAN);
    }
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut neighbours = 0.0f64;
    for (k, &v) in pushes.iter().enumerate() {
        let v = v as f64;
        low = low.min(v);
        high = high.max(v);
        let (i, j) = (k / n, k % n);
        if j + 1 < n {
            neighbours = neighbours.max((pushes[k + 1] as f64 - v).abs());
        }
        if i + 1 < n {
            neighbours = neighbours.max((pushes[k + n] as f64 - v).abs());
        }
    }
    if pushes.is_empty() {
        (0.0, 0.0)
    } else {
        (high - low, neighbours)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tilt and a poke on two mirrors: peak to valley, the neighbour difference and the
    /// steps beyond each limit, all in surface (half the OPD).
    #[test]
    fn stroke_of_a_tilt_and_a_poke() {
        let dms = [Dm::new(0.0, 3, 1.0), Dm::new(5000.0, 2, 1.0)];
        let mut record = StrokeRecord::new(2);
        let limits = StrokeLimits { peak_to_valley_nm: Some(150.0), inter_actuator_nm: Some(60.0) };
        // Mirror 0: a tilt of 100 nm OPD per actuator along x (PV 200 OPD = 100 surface,
        // neighbours 50 surface); mirror 1: one actuator at -400 OPD (PV and neighbour 200).
        let tilt = [-100.0, 0.0, 100.0, -100.0, 0.0, 100.0, -100.0, 0.0, 100.0];
        let drive: Vec<f32> = tilt.iter().copied().chain([0.0, -400.0, 0.0, 0.0]).collect();
        record.record(&dms, &drive, limits);
        assert_eq!(
            record.mirrors[0],
            MirrorStroke { peak_to_valley_nm: 100.0, inter_actuator_nm: 50.0, ..Default::default() }
        );
        assert_eq!(
            record.mirrors[1],
            MirrorStroke {
                peak_to_valley_nm: 200.0,
                inter_actuator_nm: 200.0,
                steps_beyond_stroke: 1,
                steps_beyond_inter_actuator: 1
            }
        );
        // A flat step keeps the maxima and adds no step beyond; a NaN is beyond both.
        record.record(&dms, &[0.0; 13], limits);
        let mut bad = vec![0.0f32; 13];
        bad[0] = f32::NAN;
        record.record(&dms, &bad, limits);
        assert_eq!(record.steps, 3);
        assert_eq!(record.mirrors[0].peak_to_valley_nm, 100.0);
        assert_eq!((record.mirrors[0].steps_beyond_stroke, record.mirrors[0].steps_beyond_inter_actuator), (1, 1));
        assert_eq!(record.mirrors[1].steps_beyond_stroke, 1);
        // Without limits nothing is beyond.
        let mut free = StrokeRecord::new(2);
        free.record(&dms, &drive, StrokeLimits::default());
        assert_eq!(free.mirrors[1].steps_beyond_stroke, 0);
    }
}
