//! The natural guide stars' own frame rate (`simulation.ngs_frame_steps`, the low-order
//! loop's rate) and extra delay (`simulation.ngs_extra_delay_steps`): what a run gives the
//! reconstructor from its natural sensors between their measurements.
//!
//! A natural sensor integrates `N = ngs_frame_steps` loop frames, each seen through that
//! frame's mirrors (the commands the reconstructor's slopes of that step are measured
//! through, a^(1 - delay)); at the end of the last frame its measurement is their mean plus
//! one noise draw, and with it the mean of the mirrors' model slopes over the same frames
//! (`Plan::sensor_mirror_slopes`, the operator the closed loop's pseudo-open-loop slopes
//! add): their sum is the measurement's pseudo-open-loop slopes, the atmosphere alone. That
//! value reaches the reconstruction `ngs_extra_delay_steps` steps later and is held until the
//! next one. Each step the sensor's slopes given to the reconstructor are the held
//! pseudo-open-loop slopes less the model slopes of that step's measured commands, so that
//! the reconstructor's own pseudo-open-loop sum gives back the held value: the lasers keep the
//! loop's rate, the natural stars' information arrives at theirs. In open loop the model
//! slopes are zero. Before the first measurement arrives the held value is zero.

use std::collections::VecDeque;

use fewha_core::config::GuideStar;
use fewha_core::Plan;

/// One natural sensor's place in the slope vector.
#[derive(Clone, Copy, Debug)]
struct Natural {
    /// The sensor's index.
    g: usize,
    /// Its slopes' offset and length.
    offset: usize,
    len: usize,
}

/// The natural sensors' frames in progress, the measurements on their way, and the ones held.
#[derive(Debug)]
pub struct LowOrder {
    frame_steps: usize,
    extra_delay: usize,
    sensors: Vec<Natural>,
    /// Per sensor, the sums over the frame in progress: the slopes, the mirrors' model slopes.
    slope_sums: Vec<Vec<f64>>,
    model_sums: Vec<Vec<f64>>,
    /// Measurements on their way (the step of their first use, one slope vector per sensor).
    pending: VecDeque<(usize, Vec<Vec<f32>>)>,
    /// The pseudo-open-loop slopes the reconstructor is given now, per sensor.
    held: Vec<Vec<f32>>,
    /// Per sensor, the mirrors' model slopes of this step's measured commands.
    models: Vec<Vec<f32>>,
    scratch: Vec<f32>,
}

impl LowOrder {
    /// The natural sensors of `plan`, when their frame is longer than a step or their
    /// measurements come later: `None` otherwise (then they are the lasers' like, every
    /// step), or when there is none.
    pub fn new(plan: &Plan, frame_steps: usize, extra_delay: usize) -> Option<Self> {
        let cfg = plan.config();
        let sensors: Vec<Natural> = (cfg.wfs.iter().enumerate())
            .filter(|(_, w)| w.guide_star == GuideStar::Natural)
            .map(|(g, w)| Natural { g, offset: cfg.slope_offset(g), len: w.slope_len() })
            .collect();
        if (frame_steps <= 1 && extra_delay == 0) || sensors.is_empty() {
            return None;
        }
        Some(Self {
            frame_steps: frame_steps.max(1),
            extra_delay,
            slope_sums: sensors.iter().map(|s| vec![0.0; s.len]).collect(),
            model_sums: sensors.iter().map(|s| vec![0.0; s.len]).collect(),
            pending: VecDeque::new(),
            held: sensors.iter().map(|s| vec![0.0; s.len]).collect(),
            models: sensors.iter().map(|s| vec![0.0; s.len]).collect(),
            scratch: vec![0.0; plan.mirror_slopes_scratch_len()],
            sensors,
        })
    }

    /// Whether sensor `g` is one of the natural sensors this handles (their noise is drawn
    /// here, once per measurement).
    pub fn handles(&self, g: usize) -> bool {
        self.sensors.iter().any(|s| s.g == g)
    }

    /// Step `t`: adds the natural sensors' noiseless `slopes` of this frame (seen through
    /// `measured`, the commands the reconstructor's slopes are measured through; `None` in
    /// open loop) to their frame, ends the frame when it is complete (`perturb` adds one
    /// noise draw to sensor `g`'s mean slopes), and replaces the natural sensors' part of
    /// `slopes` by what the reconstructor is given.
    pub fn step(
        &mut self,
        plan: &Plan,
        t: usize,
        measured: Option<&[f32]>,
        slopes: &mut [f32],
        mut perturb: impl FnMut(usize, &mut [f32]),
    ) {
        let frame_ends = (t + 1).is_multiple_of(self.frame_steps);
        let mut measurement = Vec::new();
        for (k, s) in self.sensors.iter().enumerate() {
            let model = &mut self.models[k];
            match measured {
                Some(commands) => {
                    // The lengths are the plan's own: the call cannot fail.
                    if plan.sensor_mirror_slopes(s.g, commands, model, &mut self.scratch).is_err() {
                        model.fill(0.0);
                    }
                }
                None => model.fill(0.0),
            }
            let own = &mut slopes[s.offset..s.offset + s.len];
            for ((sum, model_sum), (v, m)) in
                self.slope_sums[k].iter_mut().zip(self.model_sums[k].iter_mut()).zip(own.iter().zip(model.iter()))
            {
                *sum += f64::from(*v);
                *model_sum += f64::from(*m);
            }
            if frame_ends {
                let n = self.frame_steps as f64;
                let mut mean: Vec<f32> = self.slope_sums[k].iter().map(|v| (v / n) as f32).collect();
                perturb(s.g, &mut mean);
                for (v, m) in mean.iter_mut().zip(&self.model_sums[k]) {
                    *v += (m / n) as f32;
                }
                measurement.push(mean);
                self.slope_sums[k].fill(0.0);
                self.model_sums[k].fill(0.0);
            }
        }
        if frame_ends {
            self.pending.push_back((t + self.extra_delay, measurement));
        }
        while self.pending.front().is_some_and(|(ready, _)| *ready <= t) {
            if let Some((_, arrived)) = self.pending.pop_front() {
                self.held = arrived;
            }
        }
        for (k, s) in self.sensors.iter().enumerate() {
            let own = &mut slopes[s.offset..s.offset + s.len];
            for ((v, held), m) in own.iter_mut().zip(&self.held[k]).zip(&self.models[k]) {
                *v = held - m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::scenario;
    use crate::storage::Storage;

    /// On ltao-small's natural sensor, frames of 2 steps arriving 1 step late: the
    /// reconstructor's pseudo-open-loop sum (given slopes plus the model slopes of the
    /// measured commands) is the held measurement's, which is the mean of its frame's slopes
    /// and model slopes, plus one noise draw per frame.
    #[test]
    fn the_held_measurement_is_the_frames_pseudo_open_loop_mean() {
        let preset = scenario("ltao-small").expect("preset").reconstructor;
        let cfg = preset.config();
        let mut storage = Storage::new(&cfg).expect("layout");
        let r = storage.build(preset.config()).expect("plan");
        let plan = r.plan();
        let g = cfg.wfs.iter().position(|w| w.guide_star == GuideStar::Natural).expect("an NGS");
        let (offset, len) = (cfg.slope_offset(g), cfg.wfs[g].slope_len());
        let mut low = LowOrder::new(plan, 2, 1).expect("handled");
        assert!(low.handles(g) && !low.handles(0));
        assert!(LowOrder::new(plan, 1, 0).is_none());
        let model_of = |commands: &[f32]| {
            let mut model = vec![0.0; len];
            let mut scratch = vec![0.0; plan.mirror_slopes_scratch_len()];
            plan.sensor_mirror_slopes(g, commands, &mut model, &mut scratch).expect("lengths");
            model
        };
        let n = cfg.command_len();
        let commands: Vec<Vec<f32>> =
            (0..8).map(|t| (0..n).map(|i| ((i * 7 + t * 13) % 17) as f32 - 8.0).collect()).collect();
        let measured: Vec<Vec<f32>> = (0..8).map(|t| vec![10.0 * t as f32 + 1.0; len]).collect();
        let mut draws = 0;
        let mut given = Vec::new();
        for t in 0..8 {
            let mut slopes = vec![0.0f32; cfg.slope_len()];
            slopes[offset..offset + len].copy_from_slice(&measured[t]);
            low.step(plan, t, Some(&commands[t]), &mut slopes, |sensor, mean| {
                assert_eq!(sensor, g);
                draws += 1;
                mean.iter_mut().for_each(|v| *v += 0.5);
            });
            let model = model_of(&commands[t]);
            given.push((0..len).map(|i| slopes[offset + i] + model[i]).collect::<Vec<f32>>());
        }
        assert_eq!(draws, 4, "one noise draw per frame of 2 steps");
        // Nothing before the first frame (steps 0, 1) arrives at step 2 (ended at 1, one late).
        assert!(given[0].iter().chain(&given[1]).all(|v| v.abs() < 1e-3), "{:?}", &given[..2]);
        for (t, pol) in given.iter().enumerate().skip(2) {
            let end = (t - 2) / 2 * 2 + 1; // the last frame that ended at least a step before
            let (ma, mb) = (model_of(&commands[end - 1]), model_of(&commands[end]));
            for i in 0..len {
                let expected = (measured[end - 1][i] + measured[end][i]) / 2.0 + 0.5 + (ma[i] + mb[i]) / 2.0;
                assert!(
                    (pol[i] - expected).abs() <= 1e-4 * expected.abs().max(1.0),
                    "step {t}: {} vs {expected}",
                    pol[i]
                );
            }
        }
        // Open loop: no model slopes, the held mean itself.
        let mut open = LowOrder::new(plan, 2, 0).expect("handled");
        let mut slopes = vec![0.0f32; cfg.slope_len()];
        for (t, frame) in measured.iter().take(2).enumerate() {
            slopes[offset..offset + len].copy_from_slice(frame);
            open.step(plan, t, None, &mut slopes, |_, _| {});
        }
        assert!(
            slopes[offset..offset + len].iter().all(|v| (*v - 6.0).abs() < 1e-5),
            "{:?}",
            &slopes[offset..offset + len]
        );
    }
}
