//! The host side of the reference sequence (`fewha_core::reference`): the per-step lines that
//! the firmware prints under QEMU, computed here with any executor, so that `cargo xtask equiv`
//! and the golden test compare like with like.

use fewha_core::reference::{fingerprint, SlopeSequence, CONFIG, SEED, STEPS};
use fewha_core::{Executor, Frame};
use fewha_host::storage::Storage;

/// One step's outcome, in the firmware's line format:
/// `step <k> <good|bad> iterations <n> commands <hex16> state <hex16>`.
pub fn line(k: usize, frame: &Frame, iterations: u32, fingerprint: (u64, u64)) -> String {
    let verdict = if *frame == Frame::Good { "good" } else { "bad" };
    format!("step {k} {verdict} iterations {iterations} commands {:016x} state {:016x}", fingerprint.0, fingerprint.1)
}

/// The reference sequence on `exec`: one line per step.
pub fn run<E: Executor>(exec: &E) -> Result<Vec<String>, fewha_core::Error> {
    let mut storage = Storage::new(&CONFIG);
    let r = storage.build(CONFIG)?;
    let (plan, mut state, scratch) = (r.plan, r.state, r.scratch);
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; CONFIG.slope_len()];
    let mut lines = Vec::with_capacity(STEPS);
    for k in 0..STEPS {
        sequence.fill(&mut slopes);
        let status = plan.step(exec, &mut state, scratch, &slopes)?;
        lines.push(line(k, &status.frame, status.iterations, fingerprint(&state)));
    }
    Ok(lines)
}
