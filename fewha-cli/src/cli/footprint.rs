//! `fewha footprint`: the memory audit of a configuration, for choosing hardware before
//! building firmware. Every buffer the core needs (name, element type, count, bytes), split
//! into plan, state and scratch, with totals; the same table `fewha_core::Footprint` computes
//! in `const` context, so a firmware's static arrays are exactly these sizes.

use super::{CliError, ScenarioArgs, SizingArgs};
use clap::Args;
use fewha_core::footprint::Class;
use fewha_core::{Config, Footprint};

#[derive(Args, Debug)]
pub(super) struct FootprintArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    sizing: SizingArgs,
    /// The reference configuration the firmware runs (`fewha_core::reference::CONFIG`)
    /// instead of a scenario.
    #[arg(long, conflicts_with_all = ["preset", "config", "layers", "subapertures", "iterations"])]
    reference: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

fn class_name(class: Class) -> &'static str {
    match class {
        Class::Plan => "plan",
        Class::State => "state",
        Class::Scratch => "scratch",
    }
}

fn report(name: &str, cfg: &Config, json: bool) -> Result<(), CliError> {
    cfg.validate()?;
    let footprint = Footprint::new(cfg)?;
    let totals = [Class::Plan, Class::State, Class::Scratch].map(|c| footprint.total(c));
    // The table's own row (a `Reconstructor`: the plan's tables and its views), one figure in
    // the table, the footer and the JSON.
    let descriptor = footprint.buffers.iter().find(|b| b.name == "plan.descriptor").map_or(0, |b| b.bytes);
    if json {
        let buffers: Vec<_> = footprint
            .buffers
            .iter()
            .map(|b| {
                serde_json::json!({
                    "name": b.name, "class": class_name(b.class), "element": b.element,
                    "count": b.count, "bytes": b.bytes,
                })
            })
            .collect();
        let out = serde_json::json!({
            "case": name,
            "layers": cfg.layers.len(),
            "mirrors": cfg.dms.len(),
            "iterations": cfg.solver.iterations,
            "subapertures": cfg.wfs.iter().map(|w| w.subapertures).max().unwrap_or(0),
            "buffers": buffers,
            "plan_bytes": totals[0],
            "state_bytes": totals[1],
            "scratch_bytes": totals[2],
            "total_bytes": footprint.total_bytes(),
            "plan_descriptor_bytes": descriptor,
        });
        fewha_host::outln!("{}", serde_json::to_string_pretty(&out).map_err(|e| CliError::failed(e.to_string()))?)?;
        return Ok(());
    }
    fewha_host::outln!(
        "fewha footprint: {name} ({} WFS, L = {}, M = {}, {} PCG iterations)\n",
        cfg.wfs.len(),
        cfg.layers.len(),
        cfg.dms.len(),
        cfg.solver.iterations
    )?;
    fewha_host::outln!("{footprint}")?;
    let mib = |b: usize| b as f64 / (1024.0 * 1024.0);
    fewha_host::outln!(
        "\nplan {} B ({:.2} MiB, of which the descriptor {} B on this target, the table's plan.descriptor), state {} B ({:.2} MiB), scratch {} B ({:.2} MiB), total {} B ({:.2} MiB)",
        totals[0],
        mib(totals[0]),
        descriptor,
        totals[1],
        mib(totals[1]),
        totals[2],
        mib(totals[2]),
        footprint.total_bytes(),
        mib(footprint.total_bytes())
    )?;
    Ok(())
}

pub(super) fn run(args: &FootprintArgs) -> Result<(), CliError> {
    if args.reference {
        return report("reference (the firmware's configuration)", &fewha_core::reference::CONFIG, args.json);
    }
    let (name, scenario) = super::load_scenario(&args.scenario)?;
    let preset = args.sizing.apply(scenario.reconstructor)?;
    report(&args.sizing.label(&name, &preset), &preset.config(), args.json)
}
