//! The `fewha` command line. The simulation (`fewha simulate`, the default) comes with the
//! simulation issue; until then the default run builds the MAORY plan, prints its
//! configuration and footprint, and runs a few reconstruction steps on zero slopes.

use fewha_core::{Layout, Plan, PlanStorage, Serial, State};
use fewha_host::presets;
use std::time::Instant;

fn main() {
    let preset = presets::maory(6, 4);
    let config = preset.config();
    println!("fewha: the MAORY benchmark configuration (L = M = 6, 4 PCG iterations)");
    for (l, layer) in config.layers.iter().enumerate() {
        println!(
            "  layer {l}: height {:8.1} m, C_n^2 fraction {:.4}, {} x {} points",
            layer.height, layer.cn2_fraction, layer.size, layer.size
        );
    }
    let layout = Layout::new(&config);
    println!("{}", fewha_core::Footprint::new(&config));
    let mut f32s = vec![0.0; layout.plan_f32_len];
    let mut u32s = vec![0; layout.plan_u32_len];
    let mut u8s = vec![0; layout.plan_u8_len];
    let mut scratch = vec![0.0; layout.scratch_len];
    let mut state_buffer = vec![0.0; layout.state_len];
    let started = Instant::now();
    let plan = match Plan::new(config, PlanStorage { f32s: &mut f32s, u32s: &mut u32s, u8s: &mut u8s }, &mut scratch) {
        Ok(plan) => plan,
        Err(e) => {
            eprintln!("fewha: {e}");
            std::process::exit(1);
        }
    };
    println!("plan built in {:.2} s (alpha = {:.3e})", started.elapsed().as_secs_f64(), plan.alpha());
    let mut state = match State::new(&plan, &mut state_buffer) {
        Ok(state) => state,
        Err(e) => {
            eprintln!("fewha: {e}");
            std::process::exit(1);
        }
    };
    // Deterministic non-zero slopes, so the PCG runs its iterations.
    let slopes: Vec<f32> = (0..config.slope_len()).map(|i| 100.0 * (i as f32 * 0.37).sin()).collect();
    for _ in 0..5 {
        let started = Instant::now();
        match plan.step(&Serial, &mut state, &mut scratch, &slopes) {
            Ok(status) => println!("step: {:.2} ms, {:?}", started.elapsed().as_secs_f64() * 1e3, status),
            Err(e) => eprintln!("fewha: {e}"),
        }
    }
    println!("not yet: `fewha simulate` (the closed-loop simulation) comes with the simulation issue");
}
