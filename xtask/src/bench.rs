//! `cargo xtask bench`: the paper's benchmark studies in one command, each case one
//! `fewha bench --json` run of the release binary:
//!
//! - threads: serial, then rayon's pool and the hot team with 1, 2, 4, 8, 16 threads and the
//!   machine's core count (MAORY, L = M = 6, 4 iterations; beyond the cores oversubscribed);
//! - on the team with all cores: L = M = 3 .. 9; PCG iterations 4 .. 8; LGS subapertures
//!   n_s = 80 .. 300 (DM 1 n_s + 1 actuators, layers the next power of two);
//! - per-operator times (W, P, Gamma) in every case, and the dense-MVM baseline once.
//!
//! `--steps N` sets the timed steps per case (10^4 steps give the tightest figures; the default here is
//! 2000 to keep the whole study to minutes on two cores); `--quick` runs one case per study.

use std::path::Path;
use std::process::{Command, ExitCode};

/// One field of the flat JSON `fewha bench` prints (a number), by key.
fn number(json: &str, key: &str) -> Option<f64> {
    let at = json.find(&format!("\"{key}\""))?;
    let rest = &json[at + key.len() + 2..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start();
    let end = rest.find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c))).unwrap_or(rest.len());
    rest[..end].parse().ok()
}

fn case(binary: &Path, args: &[String]) -> Result<String, String> {
    let output = Command::new(binary)
        .arg("bench")
        .args(args)
        .arg("--json")
        .output()
        .map_err(|e| format!("cannot run {}: {e}", binary.display()))?;
    if !output.status.success() {
        return Err(format!("fewha bench {}: {}", args.join(" "), String::from_utf8_lossy(&output.stderr)));
    }
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
}

fn row(label: &str, json: &str) {
    let get = |k| number(json, k).unwrap_or(f64::NAN);
    println!(
        "  {label:<18} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.2} {:>8.2} {:>6.1}% {:>8.1} {:>8.1} {:>8.1}",
        get("min_ms"),
        get("median_ms"),
        get("p99_ms"),
        get("p999_ms"),
        get("max_ms"),
        get("flops") / 1e6,
        get("gflops"),
        100.0 * get("gflops") / get("peak_gflops"),
        get("wavelet_us"),
        get("propagation_us"),
        get("shack_hartmann_us"),
    );
}

fn header(title: &str) {
    println!("\n{title}");
    println!(
        "  {:<18} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>7} {:>8} {:>8} {:>8}",
        "case", "min ms", "median", "p99", "p99.9", "max", "Mflop", "GFLOP/s", "peak", "W us", "P us", "Gamma us"
    );
}

/// Runs the studies.
pub fn run(root: &Path, args: &[String]) -> ExitCode {
    let mut steps = "2000".to_string();
    let mut quick = false;
    let mut iter = args.iter();
    while let Some(arg) = iter.next() {
        match arg.as_str() {
            "--steps" => match iter.next() {
                Some(n) => steps = n.clone(),
                None => return fail("--steps needs a number"),
            },
            "--quick" => quick = true,
            other => return fail(&format!("unknown option to `bench`: {other}")),
        }
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let built = Command::new(cargo).current_dir(root).args(["build", "--release", "-p", "fewha-cli"]).status();
    if !matches!(built, Ok(s) if s.success()) {
        return fail("the release build of fewha failed");
    }
    let binary = root.join("target/release/fewha");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let base = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> =
            ["--preset", "maory", "--steps", &steps, "--warmup", "50"].iter().map(|s| s.to_string()).collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let mut ok = true;
    let mut run_case = |label: &str, args: Vec<String>| match case(&binary, &args) {
        Ok(json) => {
            row(label, &json);
            Some(json)
        }
        Err(e) => {
            eprintln!("  {label}: {e}");
            ok = false;
            None
        }
    };

    header("threads (MAORY, L = M = 6, 4 iterations)");
    run_case("serial", base(&["--executor", "serial"]));
    let mut counts: Vec<usize> = if quick { vec![1, cores] } else { vec![1, 2, 4, 8, 16, cores] };
    counts.sort_unstable();
    counts.dedup();
    for executor in ["rayon", "team"] {
        for t in &counts {
            run_case(&format!("{executor}, {t} thr"), base(&["--executor", executor, "--threads", &t.to_string()]));
        }
    }
    let threads = cores.to_string();
    header(&format!("layers L = M ({threads} threads, 4 iterations)"));
    let layers: Vec<usize> = if quick { vec![3, 9] } else { (3..=9).collect() };
    for l in layers {
        run_case(
            &format!("L = M = {l}"),
            base(&["--executor", "team", "--threads", &threads, "--layers", &l.to_string()]),
        );
    }
    header(&format!("PCG iterations ({threads} threads, L = M = 6)"));
    let iterations: Vec<u32> = if quick { vec![4, 8] } else { (4..=8).collect() };
    for i in iterations {
        run_case(
            &format!("{i} iterations"),
            base(&["--executor", "team", "--threads", &threads, "--iterations", &i.to_string()]),
        );
    }
    header(&format!("LGS subapertures n_s ({threads} threads, L = M = 6, 4 iterations)"));
    let sizes: &[u32] = if quick { &[80, 300] } else { &[80, 120, 160, 200, 240, 300] };
    for ns in sizes {
        let few = (steps.parse::<usize>().unwrap_or(2000) / (*ns as usize / 80).pow(2).max(1)).max(50).to_string();
        let mut args = base(&["--executor", "team", "--threads", &threads, "--subapertures", &ns.to_string()]);
        let at = args.iter().position(|a| a == "--steps").map_or(0, |i| i + 1);
        args[at] = few;
        run_case(&format!("n_s = {ns}"), args);
    }
    println!("\ndense MVM baseline (commands x valid slopes, {threads} threads):");
    let mut mvm_args = base(&["--executor", "team", "--threads", &threads, "--mvm"]);
    if let Some(at) = mvm_args.iter().position(|a| a == "--steps") {
        mvm_args[at + 1] = "200".into();
    }
    match case(&binary, &mvm_args) {
        Ok(json) => {
            let tail = json.split("\"mvm\"").nth(1).unwrap_or("");
            for point in tail.split('{').skip(1).take(5) {
                let get = |k| number(point, k).unwrap_or(f64::NAN);
                println!("  {:>6} x {:>6}: {:.3} ms", get("rows"), get("columns"), get("median_ms"));
            }
            if let Some(extra) = json.split("\"mvm_extrapolated\"").nth(1) {
                println!(
                    "  MAORY size, extrapolated (rows, columns, ms): {}",
                    extra.trim_start_matches([':', ' ']).lines().take(5).collect::<String>()
                );
            }
            let result = json.split("\"result\"").nth(1).unwrap_or("");
            println!("  FEWHA at MAORY size: {:.3} ms median", number(result, "median_ms").unwrap_or(f64::NAN));
        }
        Err(e) => {
            eprintln!("  {e}");
            ok = false;
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn fail(message: &str) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(2)
}

#[cfg(test)]
mod tests {
    #[test]
    fn number_reads_json_fields() {
        let json = "{\n  \"median_ms\": 1.25e0,\n  \"flops\": 71730000, \"x\": -3}";
        assert_eq!(super::number(json, "median_ms"), Some(1.25));
        assert_eq!(super::number(json, "flops"), Some(71_730_000.0));
        assert_eq!(super::number(json, "x"), Some(-3.0));
        assert_eq!(super::number(json, "missing"), None);
    }
}
