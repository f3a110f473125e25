//! `fewha preset [NAME]`: print a built-in scenario as TOML, or list them.

use super::CliError;
use crate::files::scenario::to_toml;
use crate::presets::SCENARIOS;

pub(super) fn run(name: Option<&str>) -> Result<(), CliError> {
    match name {
        None => {
            crate::outln!("built-in scenarios (print one with `fewha preset NAME`):")?;
            for (name, about) in SCENARIOS {
                crate::outln!("  {name:<14} {about}")?;
            }
            Ok(())
        }
        Some(name) => {
            let (_, scenario) = super::load_scenario(&super::ScenarioArgs { preset: Some(name.into()), config: None })?;
            crate::out!("{}", to_toml(&scenario))?;
            Ok(())
        }
    }
}
