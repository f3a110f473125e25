//! `cargo xtask footprint [--preset NAME | --config FILE] [--layers L] [--iterations N]
//! [--subapertures NS] [--json]`: the static-memory audit.
//!
//! 1. The table of every buffer of the configuration (`fewha footprint`; without a scenario,
//!    the firmware's reference configuration).
//! 2. The worst cases of the MAORY family: L = M = 9 with 8 iterations at n_s = 80, and the
//!    n_s = 300 case (L = M = 6, 4 iterations).
//! 3. For the firmware: the `.data`, `.bss` and `.uninit` sizes read from the built ELF against
//!    the core's footprint computed on the target (they differ by the firmware's own slope
//!    buffer and a few bytes of singleton flags and runtime state, checked here), and the
//!    stack high-water mark of one step, measured under QEMU by painting the stack.
//! 4. For the Cortex-A53 firmware (MAORY, four cores): the same static check against MAORY's
//!    footprint, and every core's stack high-water mark against a bound.

use std::path::Path;
use std::process::{Command, ExitCode};

use crate::{firmware, firmware_a53};

/// Bytes the firmware may hold beyond the core's footprint and its slope buffer: the
/// singletons' "taken" flags, the plan's `Option` tag and padding, cortex-m-rt and
/// semihosting state.
const FIRMWARE_OWN_BYTES: u64 = 128;

fn fewha(binary: &Path, args: &[&str]) -> Result<String, String> {
    let out = Command::new(binary)
        .arg("footprint")
        .args(args)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", binary.display()))?;
    if !out.status.success() {
        return Err(format!("fewha footprint {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

fn json(binary: &Path, args: &[&str]) -> Result<serde_json::Value, String> {
    let mut with_json = args.to_vec();
    with_json.push("--json");
    serde_json::from_str(&fewha(binary, &with_json)?).map_err(|e| format!("fewha footprint printed bad JSON: {e}"))
}

/// The firmware's audit: ELF sections against the footprint, and the stack.
fn firmware_audit(cargo: &str, root: &Path) -> Result<serde_json::Value, String> {
    if let Some(reason) = firmware::qemu_missing() {
        return Err(format!("skipped: {reason}"));
    }
    let elf = firmware::build(cargo, root)?;
    let (data, bss, uninit) = firmware::static_sections(&elf)?;
    let out = firmware::run(&elf)?;
    let core_total = out.footprint[3] as u64;
    let statics = data + bss + uninit;
    let own = statics.checked_sub(core_total + out.inputs as u64);
    let verdict = match own {
        Some(own) if own <= FIRMWARE_OWN_BYTES => Ok(own),
        Some(own) => Err(format!("the ELF holds {own} B beyond the footprint and inputs (limit {FIRMWARE_OWN_BYTES})")),
        None => Err(format!("the ELF's statics ({statics} B) are smaller than the footprint ({core_total} B)")),
    };
    Ok(serde_json::json!({
        "target": firmware::TARGET,
        "elf": elf.display().to_string(),
        "footprint_on_target": {
            "plan": out.footprint[0], "state": out.footprint[1], "scratch": out.footprint[2], "total": out.footprint[3],
        },
        "data": data, "bss": bss, "uninit": uninit, "statics": statics,
        "inputs": out.inputs,
        "own": own,
        "check": match &verdict { Ok(_) => "ok".to_string(), Err(e) => e.clone() },
        "stack_step": out.stack_step,
        "stack_main_frame": out.stack_frame,
    }))
}

/// Bytes the Cortex-A53 firmware may hold beyond the core's MAORY footprint and its slope
/// buffer: the MMU's level-1 table (4 KiB, page-aligned), the statics' "taken" flags, the
/// team's shared counters and the console lock, with alignment.
const A53_OWN_BYTES: u64 = 8192;

/// The Cortex-A53 firmware's audit (MAORY on four cores): ELF statics against the footprint,
/// and the stack of every core against [`firmware_a53::STACK_BOUND`].
fn a53_audit(cargo: &str, root: &Path) -> Result<serde_json::Value, String> {
    if let Some(reason) = firmware_a53::qemu_missing() {
        return Err(format!("skipped: {reason}"));
    }
    let elf = firmware_a53::build(cargo, root, &[])?;
    let (data, bss, uninit) = firmware::static_sections(&elf)?;
    let out = firmware_a53::run(&elf, 4, false)?;
    let core_total = out.footprint[3] as u64;
    let statics = data + bss + uninit;
    let own = statics.checked_sub(core_total + out.inputs as u64);
    let mut problems = Vec::new();
    match own {
        Some(own) if own <= A53_OWN_BYTES => {}
        Some(own) => {
            problems.push(format!("the ELF holds {own} B beyond the footprint and inputs (limit {A53_OWN_BYTES})"))
        }
        None => {
            problems.push(format!("the ELF's statics ({statics} B) are smaller than the footprint ({core_total} B)"))
        }
    }
    for (core, bytes) in out.stacks.iter().enumerate() {
        if *bytes > firmware_a53::STACK_BOUND {
            problems.push(format!("core {core} used {bytes} B of stack (bound {})", firmware_a53::STACK_BOUND));
        }
    }
    Ok(serde_json::json!({
        "target": firmware_a53::TARGET,
        "configuration": "MAORY (fewha_core::reference::MAORY)",
        "elf": elf.display().to_string(),
        "cores": out.cores,
        "footprint_on_target": {
            "plan": out.footprint[0], "state": out.footprint[1], "scratch": out.footprint[2], "total": out.footprint[3],
        },
        "data": data, "bss": bss, "uninit": uninit, "statics": statics,
        "inputs": out.inputs,
        "own": own,
        "stacks": out.stacks,
        "stack_bound": firmware_a53::STACK_BOUND,
        "check": if problems.is_empty() { "ok".to_string() } else { problems.join("; ") },
    }))
}

/// The footprint a firmware computed on its target and its ELF's statics.
fn print_statics(a: &serde_json::Value) {
    let f = &a["footprint_on_target"];
    println!(
        "  core footprint computed on the target: plan {} + state {} + scratch {} = {} B",
        f["plan"], f["state"], f["scratch"], f["total"]
    );
    println!("  ELF statics: .data {} + .bss {} + .uninit {} = {} B", a["data"], a["bss"], a["uninit"], a["statics"]);
}

/// Runs the audit.
pub fn run(root: &Path, args: &[String]) -> ExitCode {
    let as_json = args.iter().any(|a| a == "--json");
    let passed: Vec<&str> = args.iter().map(String::as_str).filter(|a| *a != "--json").collect();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let built = Command::new(&cargo).current_dir(root).args(["build", "--release", "-p", "fewha-cli"]).status();
    if !matches!(built, Ok(s) if s.success()) {
        eprintln!("error: the release build of fewha failed");
        return ExitCode::FAILURE;
    }
    let binary = root.join("target/release/fewha");
    let selection: Vec<&str> = if passed.is_empty() { vec!["--reference"] } else { passed.clone() };
    let worst_cases: [(&str, &[&str]); 2] = [
        (
            "MAORY family worst case: L = M = 9, 8 iterations, n_s = 80",
            &["--layers", "9", "--iterations", "8", "--subapertures", "80"],
        ),
        ("n_s = 300 (L = M = 6, 4 iterations)", &["--layers", "6", "--iterations", "4", "--subapertures", "300"]),
    ];

    let result = (|| -> Result<bool, String> {
        let table = if as_json { None } else { Some(fewha(&binary, &selection)?) };
        let selected = json(&binary, &selection)?;
        let mut worst = Vec::new();
        for (label, case) in worst_cases {
            let v = json(&binary, case)?;
            worst.push((label, v));
        }
        let audit = firmware_audit(&cargo, root);
        let a53 = a53_audit(&cargo, root);
        // No QEMU here is not a failure of the audit; a firmware that fails is.
        let passed = |audit: &Result<serde_json::Value, String>| match audit {
            Ok(a) => a["check"] == "ok",
            Err(e) => e.starts_with("skipped"),
        };
        let ok = passed(&audit) && passed(&a53);
        if as_json {
            let out = serde_json::json!({
                "configuration": selected,
                "worst_cases": worst.iter().map(|(l, v)| serde_json::json!({ "case": l, "footprint": v })).collect::<Vec<_>>(),
                "firmware": match &audit { Ok(a) => a.clone(), Err(e) => serde_json::json!({ "error": e }) },
                "firmware_a53": match &a53 { Ok(a) => a.clone(), Err(e) => serde_json::json!({ "error": e }) },
            });
            println!("{}", serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?);
            return Ok(ok);
        }
        print!("{}", table.unwrap_or_default());
        println!("\nworst cases (bytes):");
        println!("  {:<58} {:>11} {:>11} {:>11} {:>11}", "case", "plan", "state", "scratch", "total");
        for (label, v) in &worst {
            let n = |k: &str| v[k].as_u64().unwrap_or(0);
            println!(
                "  {label:<58} {:>11} {:>11} {:>11} {:>11}",
                n("plan_bytes"),
                n("state_bytes"),
                n("scratch_bytes"),
                n("total_bytes")
            );
        }
        println!("\nfirmware ({}, the reference configuration):", firmware::TARGET);
        match &audit {
            Ok(a) => {
                print_statics(a);
                println!(
                    "  difference: the slope buffer {} B + the firmware's own {} B (limit {FIRMWARE_OWN_BYTES}): {}",
                    a["inputs"],
                    a["own"],
                    a["check"].as_str().unwrap_or("?")
                );
                println!(
                    "  stack high-water of one step (painted, under QEMU): {} B below the caller's frame; main's frame {} B",
                    a["stack_step"], a["stack_main_frame"]
                );
            }
            Err(e) => println!("  {e}"),
        }
        println!("\nfirmware ({}, MAORY on four cores):", firmware_a53::TARGET);
        match &a53 {
            Ok(a) => {
                print_statics(a);
                println!(
                    "  difference: the slope buffer {} B + the firmware's own {} B (limit {A53_OWN_BYTES})",
                    a["inputs"], a["own"]
                );
                println!(
                    "  stack high-water per core (painted, under QEMU): {} B (bound {} B each): {}",
                    a["stacks"],
                    a["stack_bound"],
                    a["check"].as_str().unwrap_or("?")
                );
            }
            Err(e) => println!("  {e}"),
        }
        Ok(ok)
    })();
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
