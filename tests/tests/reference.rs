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

/// The reference configuration as a scenario file (`tests/data/reference.toml`, with the
/// simulation settings of `ltao-small` around it), for the Python tests: reading it back gives
/// exactly `fewha_core::reference::CONFIG`.
fn reference_scenario() -> fewha_host::presets::Scenario {
    use fewha_core::reference::CONFIG;
    use fewha_host::presets::{Preset, PresetMode, Scenario};
    let preset = Preset {
        telescope: CONFIG.telescope,
        wfs: CONFIG.wfs.to_vec(),
        layers: CONFIG.layers.to_vec(),
        dms: CONFIG.dms.to_vec(),
        mode: PresetMode::Mcao,
        basis: CONFIG.basis,
        solver: CONFIG.solver,
        control: CONFIG.control,
        subaperture_masks: None,
        noise_covariances: None,
    };
    let mut simulation = fewha_host::presets::ltao_small().simulation;
    // The layers the simulation makes must stay below the guide stars' height and inside the
    // reconstructor's field: keep ltao-small's atmosphere, probe on axis.
    simulation.probes = vec![[0.0, 0.0]];
    Scenario { reconstructor: preset, simulation }
}

#[test]
fn the_reference_scenario_file_reads_back_as_the_reference_configuration() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/reference.toml")).unwrap_or_default();
    if std::env::var_os("FEWHA_BLESS").is_some() {
        let written = fewha_host::files::scenario::to_toml(&reference_scenario());
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/data/reference.toml"), written).expect("write");
        return;
    }
    let scenario = fewha_host::files::scenario::from_toml(&text).expect("tests/data/reference.toml parses");
    assert_eq!(scenario.reconstructor.config(), fewha_core::reference::CONFIG);
}

/// `ltao-small` fed the reference slope sequence on the serial executor, against the lines the
/// Python tests compare with (`tests/data/ltao_small_steps.txt`; `FEWHA_BLESS=1` rewrites it
/// after a deliberate change of the numerics).
#[test]
fn ltao_small_lines_match_their_golden_file() {
    let preset = fewha_host::presets::ltao_small().reconstructor;
    let lines = reference::run_preset(&preset, 24, &Serial).expect("runs");
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/ltao_small_steps.txt");
    if std::env::var_os("FEWHA_BLESS").is_some() {
        std::fs::write(path, lines.join("\n") + "\n").expect("write");
        return;
    }
    let golden = std::fs::read_to_string(path).unwrap_or_default();
    assert_eq!(lines, golden.lines().collect::<Vec<_>>(), "ltao-small against its golden lines");
}
