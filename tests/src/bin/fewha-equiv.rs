//! Prints the reference sequence's per-step lines for every host executor: the core's serial
//! executor, the thread pool and the hot team with 1, 2 and 7 threads, and the GPU, each block headed
//! `executor NAME`. The GPU block ends with `gpu <lavapipe|other> <max relative difference>
//! <bound> <adapter name>`, or is `executor gpu` then `skip <reason>` without an adapter.
//! `cargo xtask equiv` runs this beside the firmware under QEMU and compares the lines.
//! `--maory`: the same for the MAORY sequence (`fewha_core::reference::MAORY`), which the
//! Cortex-A53 firmware runs.

use std::process::ExitCode;

use fewha_core::Serial;
use fewha_host::executor::{Rayon, Team};
use fewha_tests::reference;

/// `--gpu-preset NAME [STEPS]`: only the GPU against the core on a preset's reconstructor,
/// printing the comparison summary (the device machine's check, `cargo xtask gpu`).
fn gpu_preset(name: &str, steps: usize) -> ExitCode {
    let Some(scenario) = fewha_host::presets::scenario(name) else {
        eprintln!("error: unknown preset {name}");
        return ExitCode::FAILURE;
    };
    let preset = scenario.reconstructor;
    let n = preset.config().slope_len();
    let mut sequence = fewha_core::reference::SlopeSequence::new(fewha_core::reference::SEED);
    let frames: Vec<Vec<f32>> = (0..steps)
        .map(|_| {
            let mut f = vec![0.0f32; n];
            sequence.fill(&mut f);
            f
        })
        .collect();
    match fewha_tests::gpu::compare(&preset, &frames) {
        Ok(outcome) => {
            println!("{name}: {}", outcome.summary);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The host executors the lines are computed on.
#[derive(Clone, Copy)]
enum Exec<'a> {
    Serial,
    Rayon(&'a Rayon),
    Team(&'a Team),
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [flag, name, rest @ ..] = args.as_slice() {
        if flag == "--gpu-preset" {
            let steps = rest.first().and_then(|s| s.parse().ok()).unwrap_or(20);
            return gpu_preset(name, steps);
        }
    }
    let maory = args.iter().any(|a| a == "--maory");
    let lines_of = |exec: Exec| -> Result<Vec<String>, fewha_core::Error> {
        match (exec, maory) {
            (Exec::Serial, false) => reference::run(&Serial),
            (Exec::Serial, true) => reference::run_maory(&Serial),
            (Exec::Rayon(pool), false) => reference::run(pool),
            (Exec::Rayon(pool), true) => reference::run_maory(pool),
            (Exec::Team(team), false) => reference::run(team),
            (Exec::Team(team), true) => reference::run_maory(team),
        }
    };
    let mut blocks = vec![("serial".to_string(), lines_of(Exec::Serial))];
    for threads in [1, 2, 7] {
        let runs = [
            ("rayon", Rayon::new(threads).map(|pool| lines_of(Exec::Rayon(&pool))).map_err(|e| e.to_string())),
            ("team", Team::new(threads).map(|team| lines_of(Exec::Team(&team))).map_err(|e| e.to_string())),
        ];
        for (kind, lines) in runs {
            match lines {
                Ok(lines) => blocks.push((format!("{kind}-{threads}"), lines)),
                Err(e) => {
                    eprintln!("error: cannot start {kind} with {threads} threads: {e}");
                    return ExitCode::FAILURE;
                }
            }
        }
    }
    for (name, lines) in blocks {
        println!("executor {name}");
        match lines {
            Ok(lines) => lines.iter().for_each(|l| println!("{l}")),
            Err(e) => {
                eprintln!("error: {name}: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    println!("executor gpu");
    match if maory { reference::run_gpu_maory() } else { reference::run_gpu() } {
        Ok(run) => {
            run.lines.iter().for_each(|l| println!("{l}"));
            let kind = if run.lavapipe { "lavapipe" } else { "other" };
            println!("gpu {kind} {:e} {:e} {}", run.max_relative, fewha_tests::gpu::RELATIVE_BOUND, run.adapter);
        }
        Err(e) => println!("skip {e}"),
    }
    ExitCode::SUCCESS
}
