//! Bit-equivalence of the executors (docs/design.md §3.9): the core's serial executor, the host's
//! thread pool and its hot team, each with 1, 2, 3, 7 and 16 threads, give the same bits, step
//! by step (hash of the mirror commands and of the whole state) over closed-loop sequences of
//! every mode.

use fewha_core::hash::{fold, hash, FNV_OFFSET};
use fewha_core::{Executor, Serial};
use fewha_host::executor::{GlobalPool, Rayon, Team};
use fewha_host::presets::{scenario, Preset};
use fewha_host::storage::Storage;
use fewha_tests::configs::{
    small_fit, small_ltao, small_mcao, small_mcao_elongated, small_mcao_elongated_projected, small_moao, Rng,
};

/// Per-step (commands hash, state hash) of a closed-loop sequence of `steps` frames.
fn hashes<E: Executor>(preset: &Preset, exec: &E, steps: usize) -> Vec<(u64, u64)> {
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let mut r = storage.build(preset.config()).expect("plan");
    let mut rng = Rng(99);
    let n = preset.config().slope_len();
    (0..steps)
        .map(|_| {
            let s: Vec<f32> = rng.vector(n).iter().map(|v| 20.0 * v).collect();
            let status = r.step(exec, &s).expect("step");
            assert!(!status.is_bad());
            (hash(r.state().commands()), fold(FNV_OFFSET, r.state().as_slice()))
        })
        .collect()
}

#[test]
fn thread_pool_and_team_are_bit_identical_to_serial_for_any_thread_count() {
    let ltao = scenario("ltao-small").expect("preset").reconstructor;
    for (name, preset) in [
        ("small_mcao", small_mcao()),
        ("small_ltao", small_ltao()),
        ("small_moao", small_moao()),
        ("ltao-small", ltao),
        ("elongated", small_mcao_elongated()),
        ("elongated-projected", small_mcao_elongated_projected()),
        ("L > M fit", small_fit(4)),
    ] {
        let reference = hashes(&preset, &Serial, 12);
        for threads in [1, 2, 3, 7, 16] {
            let pool = Rayon::new(threads).expect("pool");
            let got = hashes(&preset, &pool, 12);
            assert_eq!(got, reference, "{name}: {threads} threads differ from serial");
            let team = Team::new(threads).expect("team");
            assert_eq!(hashes(&preset, &team, 12), reference, "{name}: a team of {threads} differs from serial");
        }
        assert_eq!(hashes(&preset, &GlobalPool, 12), reference, "{name}: the global pool differs from serial");
        println!(
            "{name}: 12 steps, last command hash {:016x}, identical for serial, pool and team of 1, 2, 3, 7, 16 threads",
            reference[11].0
        );
    }
}
