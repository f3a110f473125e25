//! `fewha preset [NAME]`: print a built-in scenario as TOML, or list them.

use super::CliError;
use fewha_host::files::scenario::to_toml;
use fewha_host::presets::SCENARIOS;

pub(super) fn run(name: Option<&str>) -> Result<(), CliError> {
    match name {
        None => {
            fewha_host::outln!("built-in scenarios (print one with `fewha preset NAME`):")?;
            for (name, about) in SCENARIOS {
                fewha_host::outln!("  {name:<14} {about}")?;
            }
            Ok(())
        }
        Some(name) => {
            let (_, scenario) = super::load_scenario(&super::ScenarioArgs { preset: Some(name.into()), config: None })?;
            fewha_host::out!("{}", to_toml(&scenario))?;
            Ok(())
        }
    }
}
