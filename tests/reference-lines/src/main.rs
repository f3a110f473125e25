//! The reference closed-loop sequence on the core's serial executor, one line per step
//! (`step <k> <good|bad> iterations <n> commands <hex16> state <hex16>`), the format of the
//! firmware and of `fewha-equiv`. It needs nothing but the core (not even the core's
//! dev-dependencies: it is a package of its own, not an example), so `cargo xtask equiv`
//! builds it for several instruction sets (x86-64 baseline, AVX2, AVX-512) and compares the
//! lines: every SIMD width must give the same bits.

use fewha_core::reference::{SlopeSequence, StepLine, CONFIG, SEED, STEPS};
use fewha_core::{Buffers, Layout, Reconstructor, Serial};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("reference_lines: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), fewha_core::Error> {
    let layout = Layout::new(&CONFIG)?;
    let mut plan_f32 = vec![0.0; layout.plan_f32_len()];
    let mut plan_u32 = vec![0; layout.plan_u32_len()];
    let mut plan_u8 = vec![0; layout.plan_u8_len()];
    let mut state = vec![0.0; layout.state_len()];
    let mut scratch = vec![0.0; layout.scratch_len()];
    let buffers = Buffers {
        plan_f32: &mut plan_f32,
        plan_u32: &mut plan_u32,
        plan_u8: &mut plan_u8,
        state: &mut state,
        scratch: &mut scratch,
    };
    let mut reconstructor = Reconstructor::new(CONFIG, buffers)?;
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; CONFIG.slope_len()];
    for k in 0..STEPS {
        sequence.fill(&mut slopes);
        let status = reconstructor.step(&Serial, &slopes)?;
        println!("{}", StepLine::new(k, &status, reconstructor.state()));
    }
    Ok(())
}
