//! The team on the host, threads standing in for the secondary cores: the reference sequence
//! gives the golden lines that the firmware and every executor reproduce, for 1 to 4 cores.
#![allow(unsafe_code)]

use fewha_core::reference::{SlopeSequence, StepLine, CONFIG, SEED};
use fewha_core::{Buffers, Layout, Reconstructor};
use fewha_smp::{Shared, Team};

const GOLDEN: &str = include_str!("../../tests/data/reference_steps.txt");

#[test]
fn a_team_of_cores_gives_the_golden_lines() {
    for cores in [1, 2, 4] {
        let shared: &'static Shared = Box::leak(Box::new(Shared::new()));
        let secondaries: Vec<_> = (1..cores).map(|_| std::thread::spawn(|| shared.secondary_loop())).collect();
        let team = Team::new(shared, cores);
        assert_eq!(team.cores(), cores);
        let layout = Layout::new(&CONFIG).expect("a layout");
        let (mut f, mut u, mut b) =
            (vec![0.0; layout.plan_f32_len()], vec![0; layout.plan_u32_len()], vec![0; layout.plan_u8_len()]);
        let (mut state, mut scratch) = (vec![0.0; layout.state_len()], vec![0.0; layout.scratch_len()]);
        let buffers =
            Buffers { plan_f32: &mut f, plan_u32: &mut u, plan_u8: &mut b, state: &mut state, scratch: &mut scratch };
        let mut reconstructor = Reconstructor::new(CONFIG, buffers).expect("valid");
        let mut sequence = SlopeSequence::new(SEED);
        let mut slopes = vec![0.0f32; CONFIG.slope_len()];
        for (k, expected) in GOLDEN.lines().enumerate() {
            sequence.fill(&mut slopes);
            let status = reconstructor.step(&team, &slopes).expect("a valid frame");
            assert_eq!(
                StepLine::new(k, &status, reconstructor.state()).to_string(),
                expected,
                "{cores} cores, step {k}"
            );
        }
        shared.stop();
        for s in secondaries {
            s.join().expect("a secondary");
        }
    }
}
