//! Where a run's numbers come from: the fewha version and git commit, the date, the
//! scenario's name and seed, and its atmosphere, written into `summary.json` and into the
//! primary header of every FITS file `fewha simulate` writes.

use serde::{Deserialize, Serialize};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::files::fits::Card;
use crate::presets::Scenario;

/// The provenance of one run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The fewha version (the crate's).
    pub fewha_version: String,
    /// The git commit of the build (`-dirty`: with uncommitted changes; `unknown` outside git).
    pub git_commit: String,
    /// When the run's summary was made (its end, when its files are written), UTC, ISO 8601
    /// (`2026-12-15T10:09:00Z`).
    pub date_utc: String,
    /// When the run started, UTC, ISO 8601 (empty where there was no run).
    #[serde(default)]
    pub started_utc: String,
    /// The scenario's name (a built-in name or the configuration file).
    pub scenario: String,
    /// The seed of the atmosphere, noise and jitter.
    pub seed: u64,
    /// The true atmosphere's Fried parameter at 500 nm, metres.
    pub r0_m: f64,
    /// Its outer scale, metres.
    pub outer_scale_m: f64,
    /// Its turbulent layers.
    pub atmosphere_layers: usize,
    /// Its name (`[simulation.atmosphere] name`; empty when the scenario gives none).
    #[serde(default)]
    pub atmosphere: String,
    /// The telescope's diameter, metres.
    #[serde(default)]
    pub diameter_m: f64,
    /// Its central obstruction (diameter ratio).
    #[serde(default)]
    pub obstruction: f64,
    /// The zenith angle the scenario's ranges and r0 are for, degrees.
    #[serde(default)]
    pub zenith_angle_deg: f64,
    /// The loop rate, Hz.
    #[serde(default)]
    pub loop_rate_hz: f64,
    /// The integrator's gain.
    #[serde(default)]
    pub loop_gain: f64,
}

impl Provenance {
    /// The provenance of a run of `scenario` named `name`, dated now; `started` when the
    /// run began (None: not a run).
    pub fn now(name: &str, scenario: &Scenario, started: Option<SystemTime>) -> Self {
        let atmosphere = &scenario.simulation.atmosphere;
        let telescope = &scenario.reconstructor.telescope;
        Provenance {
            fewha_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: env!("FEWHA_GIT_COMMIT").to_string(),
            date_utc: iso_8601(SystemTime::now()),
            started_utc: started.map(iso_8601).unwrap_or_default(),
            diameter_m: f64::from(telescope.diameter),
            obstruction: f64::from(telescope.obstruction),
            zenith_angle_deg: scenario.simulation.zenith_angle.to_degrees(),
            loop_rate_hz: scenario.simulation.loop_rate,
            loop_gain: f64::from(scenario.reconstructor.control.gain),
            scenario: name.to_string(),
            seed: scenario.simulation.seed,
            r0_m: atmosphere.r0,
            outer_scale_m: atmosphere.outer_scale,
            atmosphere_layers: atmosphere.layers.len(),
            atmosphere: atmosphere.name.clone(),
        }
    }

    /// The FITS primary-header cards. `DATE` (when the file was written) and `DATE-BEG`
    /// (the run's start, where there was a run) in the standard's form (UTC, no zone letter);
    /// the scenario name is cut to the 68 characters of a string card.
    pub fn cards(&self) -> Vec<Card> {
        let name = fits_text(&self.scenario);
        let seed = match i64::try_from(self.seed) {
            Ok(seed) => Card::new("SEED", seed, "seed of atmosphere, noise and jitter"),
            Err(_) => Card::new("SEED", self.seed.to_string(), "seed of atmosphere, noise and jitter"),
        };
        let mut cards = vec![
            Card::new("FEWHAVER", self.fewha_version.as_str(), "fewha version"),
            Card::new("COMMIT", self.git_commit.as_str(), "git commit of the fewha build"),
            Card::new("DATE", self.date_utc.trim_end_matches('Z'), "UTC when this file was written"),
        ];
        if !self.started_utc.is_empty() {
            cards.push(Card::new("DATE-BEG", self.started_utc.trim_end_matches('Z'), "UTC start of the run"));
        }
        cards.extend([
            Card::new("SCENARIO", name, "scenario name or file"),
            seed,
            Card::new("DIAMETER", self.diameter_m, "[m] telescope diameter"),
            Card::new("OBSCUR", self.obstruction, "central obstruction (diameter ratio)"),
            Card::new("ZENANGLE", self.zenith_angle_deg, "[deg] zenith angle"),
            Card::new("LOOPRATE", self.loop_rate_hz, "[Hz] loop rate"),
            Card::new("LOOPGAIN", self.loop_gain, "integrator gain"),
            Card::new("R0", self.r0_m, "[m] Fried parameter at 500 nm, line of sight"),
            Card::new("L0", self.outer_scale_m, "[m] outer scale"),
            Card::new("NATMLAY", self.atmosphere_layers, "turbulent layers of the atmosphere"),
            Card::new("ATMOS", fits_text(&self.atmosphere), "name of the atmosphere profile"),
        ]);
        cards
    }
}

/// `text` as a FITS string value: printable ASCII, at most the 68 characters of a card.
pub fn fits_text(text: &str) -> String {
    text.chars().filter(|c| c.is_ascii() && !c.is_ascii_control()).take(68).collect()
}

/// `time` as `YYYY-MM-DDTHH:MM:SSZ` (UTC; the proleptic Gregorian calendar from the days since
/// 1970-01-01, H. Hinnant's `civil_from_days`).
pub fn iso_8601(time: SystemTime) -> String {
    let seconds = time.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rest) = (seconds.div_euclid(86_400), seconds.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z", rest / 3600, rest / 60 % 60, rest % 60)
}

#[cfg(test)]
mod tests {
    use super::iso_8601;
    use std::time::{Duration, UNIX_EPOCH};

    #[test]
    fn dates_are_iso_8601_utc() {
        assert_eq!(iso_8601(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        assert_eq!(iso_8601(UNIX_EPOCH + Duration::from_secs(951_782_400)), "2000-02-29T00:00:00Z");
        assert_eq!(iso_8601(UNIX_EPOCH + Duration::from_secs(1_797_152_945)), "2026-12-13T09:09:05Z");
    }
}
