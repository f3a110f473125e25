//! The reference sequence (`fewha_core::reference`) against the golden lines that the firmware
//! printed under QEMU on the emulated Cortex-M4F (`tests/data/reference_steps.txt`, written
//! from `cargo run --release` in `tests/firmware`): the host's serial executor and thread pool
//! must reproduce them bit for bit. `cargo xtask equiv` runs the firmware itself.

use fewha_core::Serial;
use fewha_host::executor::Rayon;
use fewha_tests::reference;

const GOLDEN: &str = include_str!("../data/reference_steps.txt");

#[test]
fn host_executors_reproduce_the_firmware_lines() {
    let golden: Vec<&str> = GOLDEN.lines().collect();
    assert_eq!(golden.len(), fewha_core::reference::STEPS);
    let serial = reference::run(&Serial).expect("the reference runs");
    assert_eq!(serial, golden, "serial executor against the firmware's lines");
    for threads in [2, 7] {
        let pool = Rayon::new(threads).expect("pool");
        assert_eq!(reference::run(&pool).expect("runs"), golden, "{threads} threads against the firmware's lines");
    }
    assert!(golden.iter().all(|l| l.contains(" good iterations 4 ")));
}
