//! The scenario file: a [`Scenario`] (reconstructor configuration and simulation settings)
//! as TOML. `fewha preset NAME` prints one ([`to_toml`]); `--config FILE` reads one
//! ([`from_toml`], [`read_file`]).
//!
//! # Schema
//!
//! ```toml
//! [telescope]             # diameter (m), obstruction (diameter ratio)
//! [[wfs]]                 # one table per sensor, in slope-vector order:
//!                         #   guide_star = "laser" | "natural", height (m, laser only),
//!                         #   subapertures, nodes_per_subaperture, direction_arcsec = [x, y],
//!                         #   noise_sigma (nm of OPD per subaperture), tip_tilt_blind,
//!                         #   illumination_threshold, active (optional: the given
//!                         #   active subapertures, n_s rows of "0"/"1")
//!                         #   noise_covariance (optional: n_s^2 triples [xx, xy, yy],
//!                         #   the per-subaperture slope-noise covariances, nm^2)
//! [[layers]]              # height (m), cn2_fraction, size (points per side), spacing (m),
//!                         #   grid_origin = "centred" (default) | "node_on_axis" (optional)
//! [[dms]]                 # height (m), actuators (per side), pitch (m)
//! [mode]                  # kind = "mcao" | "ltao" (direction_arcsec = [x, y])
//!                         #      | "moao" (directions_arcsec = [[x, y], ...])
//! [solver]                # iterations, alpha_scale or alpha (exactly one), r0 (m at 500 nm),
//!                         # wavelet = "db1".."db4", levels = "full" | integer
//! [control]               # loop = "closed" | "open", gain, remove_piston, leak (optional),
//!                         #   delay (frames, optional: 2, the two-step delay)
//! [simulation]            # the simulation's settings: the key table of docs/simulation.md
//!                         # (optional: a file without it takes the table's defaults)
//! [simulation.atmosphere] #   (made from their declaration, crate::sim::settings)
//! [[simulation.atmosphere.layers]]
//! [simulation.elongated_spots]      # (optional)
//! ```
//!
//! Every key is required (the printed presets are the templates), except `height` of a
//! natural guide star (forbidden), the mode's direction keys of the modes that do not use
//! them (forbidden), and the keys the tables mark as optional or give a default. Unknown keys
//! are errors that name the key; syntax errors carry the TOML parser's line and column.
//! [`from_toml`] then checks every value ([`crate::sim::check::check`]: physical ranges, the
//! core's validation, the simulation's settings), so that each error names the key as this
//! file writes it, with the tables of an array counted from 1 (`wfs[1].height` is the first
//! `[[wfs]]`'s), the value in the key's unit and the accepted range; [`parse`] reads without
//! those checks.
//!
//! # Exact round trip
//!
//! `from_toml(&to_toml(&s)) == s` bit for bit for every built-in scenario. The converted
//! values (directions and spot sizes in arcsec, wavelengths in micrometres, wind directions in
//! degrees) are written as the *shortest* decimal whose conversion back gives the stored value
//! exactly ([`crate::sim::units`]). The seed is a TOML integer, 0 to 2^63 - 1 (a negative one
//! is refused; a stored seed of 2^63 or above, which the checks refuse, is written as its
//! two's-complement negative).

use std::fmt;
use std::path::Path;

use fewha_core::config::{
    Basis, Control, Dm, ElongatedWeight, Elongation, GridOrigin, GuideStar, Layer, Levels, LoopMode, Regularization,
    Solver, Telescope, Wavelet, Wfs,
};
use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::{FileError, Problem};
use crate::sim::scenario::{LeastSquaresFit, Preset, PresetMode, Scenario};
use crate::sim::settings::Simulation;
use crate::sim::units::{arcsec_from_f32_radians, f32_radians_from_arcsec, ExactPair};

/// The scenario as TOML text (see the module documentation for the schema).
pub fn to_toml(scenario: &Scenario) -> String {
    let document = Document::from_scenario(scenario);
    let body = toml::to_string(&document).expect("a scenario document always serialises (no map keys, no u64 > i64)");
    format!("{HEADER}{body}")
}

const HEADER: &str = "\
# fewha scenario. Units: metres, seconds, Hz; directions in arcsec (x, y) from the axis;
# noise_sigma in nm of optical path difference per subaperture; r0 at 500 nm.
";

/// Reads a scenario from TOML text and checks every value ([`crate::sim::check::check`]).
/// Errors name the key (unknown or missing) or carry the parser's line and column; the
/// structural problems (e.g. both `alpha` and `alpha_scale`) and the values out of range are
/// [`Problem::Structure`], `KEY: reason`, with the key as the file writes it.
pub fn from_toml(text: &str) -> Result<Scenario, FileError> {
    let scenario = parse(text)?;
    crate::sim::check::check(&scenario).map_err(|e| FileError::new(Problem::Structure(e.to_string())))?;
    Ok(scenario)
}

/// Parses a scenario from TOML text without checking its values' ranges (the schema, the
/// reconstructor's structure and the seed's sign only): for round trips of any value, and for callers that check
/// with [`crate::sim::check::check`] themselves.
pub fn parse(text: &str) -> Result<Scenario, FileError> {
    let document: Document = toml::from_str(text).map_err(|e| FileError::new(Problem::Toml(one_line(text, &e))))?;
    // The seed is a TOML integer read to the u64 of the same bits (`TomlInteger`): one beyond
    // i64::MAX was negative in the file, and is refused as the file wrote it.
    let seed = document.simulation.seed;
    if seed > i64::MAX as u64 {
        let message = format!("simulation.seed: is {}; accepted: [0, {}]", seed as i64, i64::MAX);
        return Err(FileError::new(Problem::Structure(message)));
    }
    document.into_scenario().map_err(|m| FileError::new(Problem::Structure(m)))
}

/// A TOML error as one line, `line L, column C: MESSAGE` (the parser's own display is a
/// multi-line snippet with a caret; the CLI's errors are one line each, `fewha: PATH: MESSAGE`).
/// The message's own line breaks become `; `.
fn one_line(text: &str, error: &toml::de::Error) -> String {
    let message = error.message().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; ");
    match error.span() {
        Some(span) => {
            // The span is a byte offset; a start inside a UTF-8 sequence counts from its char.
            let start = (0..=span.start.min(text.len())).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
            let before = &text[..start];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("TOML parse error at line {line}, column {column}: {message}")
        }
        None => format!("TOML parse error: {message}"),
    }
}

/// Reads a scenario from a table of values (what TOML text parses to; the Python package's
/// `Scenario.from_dict` passes a dict this way) and checks every value: the table is written
/// as TOML and read by [`from_toml`], so the keys, defaults and errors are the file's (a
/// syntax error's line and column are those of the table's TOML form).
pub fn from_table(table: &toml::Table) -> Result<Scenario, FileError> {
    let text = toml::to_string(table).map_err(|e| FileError::new(Problem::Toml(e.to_string())))?;
    from_toml(&text)
}

/// The scenario as a table of values (what [`to_toml`] writes, before the text): for
/// [`from_table`], and the Python package's `Scenario.to_dict`.
pub fn to_table(scenario: &Scenario) -> toml::Table {
    toml::Table::try_from(Document::from_scenario(scenario))
        .expect("a scenario document always serialises (no map keys, no u64 > i64)")
}

/// Reads the scenario file at `path`: at most [`SCENARIO_FILE`](super::SCENARIO_FILE)
/// (4 MiB) of UTF-8 text, a device or pipe included ([`read_bounded`](super::read_bounded)).
pub fn read_file(path: impl AsRef<Path>) -> Result<Scenario, FileError> {
    let path = path.as_ref();
    let bytes = super::read_bounded(path, super::SCENARIO_FILE)?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        FileError::at(path, Problem::Format(format!("not UTF-8 text (byte {at}): not a scenario file")))
    })?;
    from_toml(&text).map_err(|e| e.with_path(path))
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Document {
    telescope: TelescopeDoc,
    wfs: Vec<WfsDoc>,
    layers: Vec<LayerDoc>,
    dms: Vec<DmDoc>,
    mode: ModeDoc,
    solver: SolverDoc,
    control: ControlDoc,
    /// Optional: a file for the reconstructor alone (a host simulator's adapter) takes the
    /// defaults of docs/simulation.md's key table.
    #[serde(default)]
    simulation: Simulation,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TelescopeDoc {
    diameter: f32,
    obstruction: f32,
}

#[derive(Serialize, Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum GuideStarKind {
    Laser,
    Natural,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WfsDoc {
    guide_star: GuideStarKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    height: Option<f32>,
    subapertures: u32,
    nodes_per_subaperture: u32,
    #[serde(deserialize_with = "pair::exact")]
    direction_arcsec: [f64; 2],
    noise_sigma: f32,
    tip_tilt_blind: bool,
    illumination_threshold: f32,
    /// Laser spot elongation (omit for a round spot).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    elongation: Option<ElongationDoc>,
    /// The active subapertures, when given (a host simulator's valid subapertures): n_s rows
    /// of n_s characters, `1` active and `0` unused, the first row the lowest y (also read:
    /// n_s rows of n_s booleans or of 0 and 1, what a numpy mask's `tolist()` gives). Omit it
    /// to measure them from the pupil and `illumination_threshold`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    active: Option<MaskDoc>,
    /// The slope-noise covariance of each subaperture, when given (a host's calibrated
    /// noise): n_s^2 triples `[c_xx, c_xy, c_yy]` in nm^2, row-major from the lowest y (the
    /// values of unused subapertures are not read; also read: n_s rows of n_s triples, what
    /// a numpy `(n_s, n_s, 3)` array's `tolist()` gives). Omit it to weight by `noise_sigma`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    noise_covariance: Option<CovarianceDoc>,
}

/// Given noise covariances, as the file writes them (`Triples`) or in rows.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum CovarianceDoc {
    Triples(Vec<[f32; 3]>),
    Rows(Vec<Vec<[f32; 3]>>),
}

/// A given mask's rows, as the file writes them (`Text`) or as lists of values.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum MaskDoc {
    Text(Vec<String>),
    Booleans(Vec<Vec<bool>>),
    Numbers(Vec<Vec<u8>>),
}

/// A sensor's given mask as the file writes it: n_s rows of `0` and `1`.
fn mask_rows(mask: &[u8], ns: usize) -> Vec<String> {
    mask.chunks(ns.max(1)).map(|row| row.iter().map(|&v| if v != 0 { '1' } else { '0' }).collect()).collect()
}

/// A sensor's given mask from its rows; the error names `wfs[i].active` (from 1).
fn mask_from_rows(rows: &MaskDoc, ns: usize, i: usize) -> Result<Vec<u8>, String> {
    let key = format!("wfs[{}].active", i + 1);
    let values: Vec<Vec<u8>> = match rows {
        MaskDoc::Text(rows) => rows
            .iter()
            .map(|r| {
                r.chars()
                    .map(|c| {
                        if c == '1' {
                            1
                        } else if c == '0' {
                            0
                        } else {
                            u8::MAX
                        }
                    })
                    .collect()
            })
            .collect(),
        MaskDoc::Booleans(rows) => rows.iter().map(|r| r.iter().map(|&b| u8::from(b)).collect()).collect(),
        MaskDoc::Numbers(rows) => rows.clone(),
    };
    if values.len() != ns || values.iter().any(|r| r.len() != ns) {
        return Err(format!("{key}: must be {ns} rows of {ns} values (the sensor's subapertures)"));
    }
    if values.iter().flatten().any(|&v| v > 1) {
        return Err(format!("{key}: every value must be 0 (unused) or 1 (active)"));
    }
    Ok(values.concat())
}

/// The preset's masks from each sensor's given one (`None` when no sensor gives one); a
/// sensor without one gets the pupil's, so that the core's all-sensor mask is complete.
fn given_masks(preset: &Preset, rows: &[Option<MaskDoc>]) -> Result<Option<Vec<u8>>, String> {
    if rows.iter().all(Option::is_none) {
        return Ok(None);
    }
    let measured = preset.measured_masks();
    let mut all = Vec::new();
    for (i, (w, own)) in preset.wfs.iter().zip(rows).enumerate() {
        match own {
            Some(rows) => all.extend(mask_from_rows(rows, w.subapertures as usize, i)?),
            None => all.extend_from_slice(&measured[i]),
        }
    }
    Ok(Some(all))
}

/// The preset's noise covariances from each sensor's given ones (`None` when no sensor gives
/// them); a sensor without them gets `noise_sigma^2` on both axes, its round weight.
fn given_covariances(preset: &Preset, given: &[Option<CovarianceDoc>]) -> Result<Option<Vec<f32>>, String> {
    if given.iter().all(Option::is_none) {
        return Ok(None);
    }
    let mut all = Vec::new();
    for (i, (w, own)) in preset.wfs.iter().zip(given).enumerate() {
        let n = w.subapertures as usize * w.subapertures as usize;
        let triples = match own {
            Some(CovarianceDoc::Triples(t)) => Some(t.clone()),
            Some(CovarianceDoc::Rows(rows)) if rows.iter().all(|r| r.len() == rows.len()) => Some(rows.concat()),
            Some(CovarianceDoc::Rows(_)) => Some(Vec::new()),
            None => None,
        };
        match triples {
            Some(triples) if triples.len() == n => all.extend(triples.iter().flatten()),
            Some(_) => {
                return Err(format!(
                    "wfs[{}].noise_covariance: must be {n} triples [c_xx, c_xy, c_yy] (one per subaperture)",
                    i + 1
                ))
            }
            None => {
                let v = w.noise_sigma * w.noise_sigma;
                all.extend((0..n).flat_map(|_| [v, 0.0, v]));
            }
        }
    }
    Ok(Some(all))
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ElongationDoc {
    /// Launch position in the pupil, metres.
    launch: [f32; 2],
    /// Sodium layer thickness, metres.
    sodium_thickness: f32,
    /// Round spot size, arcsec.
    spot_size_arcsec: f64,
    /// The weight of a tip-tilt-blind sensor: "map" (the exact MAP weight, the default) or
    /// "projected" (Pi B Pi).
    #[serde(default)]
    weight: WeightDoc,
}

#[derive(Clone, Copy, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum WeightDoc {
    #[default]
    Map,
    Projected,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LayerDoc {
    height: f32,
    cn2_fraction: f32,
    size: u32,
    spacing: f32,
    /// Optional: "centred" (the default, left out when written) or "node_on_axis".
    #[serde(default, skip_serializing_if = "OriginDoc::is_centred")]
    grid_origin: OriginDoc,
}

#[derive(Serialize, Deserialize, Clone, Copy, Default, PartialEq)]
#[serde(rename_all = "snake_case")]
enum OriginDoc {
    #[default]
    Centred,
    NodeOnAxis,
}

impl OriginDoc {
    fn is_centred(&self) -> bool {
        *self == OriginDoc::Centred
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DmDoc {
    height: f32,
    actuators: u32,
    pitch: f32,
}

#[derive(Serialize, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum ModeKind {
    Mcao,
    Ltao,
    Moao,
    /// MCAO with the least-squares fit (L > M).
    #[serde(rename = "mcao-fit")]
    McaoFit,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModeDoc {
    kind: ModeKind,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "pair::exact_option")]
    direction_arcsec: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "pair::exact_list_option")]
    directions_arcsec: Option<Vec<[f64; 2]>>,
    /// mcao-fit: the optimisation directions' weights.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    weights: Option<Vec<f32>>,
    /// mcao-fit: CG iterations per step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fit_iterations: Option<u32>,
}

/// A wavelet by its name (`"db3"`): the core's name table ([`Wavelet::NAMES`]), so that an
/// unknown name is refused with the list of the known ones.
#[derive(Clone, Copy)]
struct WaveletDoc(Wavelet);

impl Serialize for WaveletDoc {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.0.name())
    }
}

impl<'de> Deserialize<'de> for WaveletDoc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct NameVisitor;
        impl Visitor<'_> for NameVisitor {
            type Value = WaveletDoc;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a wavelet name")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<WaveletDoc, E> {
                Wavelet::from_name(v).map(WaveletDoc).ok_or_else(|| E::unknown_variant(v, &Wavelet::NAMES))
            }
        }
        d.deserialize_str(NameVisitor)
    }
}

/// `"full"` or a number of levels.
#[derive(Clone, Copy)]
struct LevelsDoc(Levels);

impl Serialize for LevelsDoc {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0 {
            Levels::Full => s.serialize_str("full"),
            Levels::Fixed(j) => s.serialize_u32(j),
        }
    }
}

impl<'de> Deserialize<'de> for LevelsDoc {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct LevelsVisitor;
        impl Visitor<'_> for LevelsVisitor {
            type Value = LevelsDoc;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("\"full\" or a non-negative integer")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<LevelsDoc, E> {
                if v == "full" {
                    Ok(LevelsDoc(Levels::Full))
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<LevelsDoc, E> {
                u32::try_from(v)
                    .map(|j| LevelsDoc(Levels::Fixed(j)))
                    .map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<LevelsDoc, E> {
                u32::try_from(v)
                    .map(|j| LevelsDoc(Levels::Fixed(j)))
                    .map_err(|_| E::invalid_value(de::Unexpected::Unsigned(v), &self))
            }
        }
        d.deserialize_any(LevelsVisitor)
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SolverDoc {
    iterations: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    alpha_scale: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    alpha: Option<f32>,
    r0: f32,
    wavelet: WaveletDoc,
    levels: LevelsDoc,
}

#[derive(Serialize, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum LoopDoc {
    Closed,
    Open,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlDoc {
    #[serde(rename = "loop")]
    loop_mode: LoopDoc,
    gain: f32,
    /// Remove the layers' and mirrors' pistons every step (on when absent).
    #[serde(default = "piston_removal_default")]
    remove_piston: bool,
    /// The integrator's leak in [0, 1) (0 when absent).
    #[serde(default)]
    leak: f32,
    /// The loop's delay in frames, 1 to 8 (2, the two-step delay, when absent).
    #[serde(default = "delay_default")]
    delay: u32,
}

fn delay_default() -> u32 {
    Control::TWO_STEP_DELAY
}

fn piston_removal_default() -> bool {
    true
}

/// `[x, y]` directions of the reconstructor's tables with exactly two values
/// ([`ExactPair`]).
mod pair {
    use super::ExactPair;
    use serde::{Deserialize, Deserializer};

    pub(super) fn exact<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        ExactPair::deserialize(d).map(|p| p.0)
    }

    pub(super) fn exact_option<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
        exact(d).map(Some)
    }

    pub(super) fn exact_list_option<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
        Ok(Some(Vec::<ExactPair>::deserialize(d)?.into_iter().map(|p| p.0).collect()))
    }
}

// ---- scenario <-> document ----------------------------------------------------------------

impl Document {
    fn from_scenario(s: &Scenario) -> Self {
        let p = &s.reconstructor;
        let pair32 = |d: [f32; 2]| [arcsec_from_f32_radians(d[0]), arcsec_from_f32_radians(d[1])];
        let plain = |kind| ModeDoc {
            kind,
            direction_arcsec: None,
            directions_arcsec: None,
            weights: None,
            fit_iterations: None,
        };
        let mode = match &p.mode {
            PresetMode::McaoFit(f) => ModeDoc {
                directions_arcsec: Some(f.directions.iter().map(|&d| pair32(d)).collect()),
                weights: Some(f.weights.clone()),
                fit_iterations: Some(f.iterations),
                ..plain(ModeKind::McaoFit)
            },
            PresetMode::Ltao(d) => ModeDoc { direction_arcsec: Some(pair32(*d)), ..plain(ModeKind::Ltao) },
            PresetMode::Moao(directions) => ModeDoc {
                directions_arcsec: Some(directions.iter().map(|&d| pair32(d)).collect()),
                ..plain(ModeKind::Moao)
            },
            PresetMode::Mcao => plain(ModeKind::Mcao),
        };
        let (alpha_scale, alpha) = match p.solver.regularization {
            Regularization::Physical { scale } => (Some(scale), None),
            Regularization::Fixed(a) => (None, Some(a)),
        };
        Document {
            telescope: TelescopeDoc { diameter: p.telescope.diameter, obstruction: p.telescope.obstruction },
            wfs: p
                .wfs
                .iter()
                .enumerate()
                .map(|(g, w)| {
                    let ns = w.subapertures as usize;
                    let active = p
                        .subaperture_masks
                        .as_ref()
                        .map(|m| MaskDoc::Text(mask_rows(p.config().subaperture_mask_of(m, g), ns)));
                    let noise_covariance = p.noise_covariances.as_ref().map(|c| {
                        let triples = p.config().noise_covariance_of(c, g).chunks_exact(3);
                        CovarianceDoc::Triples(triples.map(|t| [t[0], t[1], t[2]]).collect())
                    });
                    let (guide_star, height) = match w.guide_star {
                        GuideStar::Natural => (GuideStarKind::Natural, None),
                        GuideStar::Laser { height } => (GuideStarKind::Laser, Some(height)),
                    };
                    WfsDoc {
                        guide_star,
                        height,
                        subapertures: w.subapertures,
                        nodes_per_subaperture: w.nodes_per_subaperture,
                        direction_arcsec: pair32(w.direction),
                        noise_sigma: w.noise_sigma,
                        tip_tilt_blind: w.tip_tilt_blind,
                        illumination_threshold: w.illumination_threshold,
                        elongation: w.elongation.map(|e| ElongationDoc {
                            launch: e.launch,
                            sodium_thickness: e.sodium_thickness,
                            spot_size_arcsec: arcsec_from_f32_radians(e.spot_size),
                            weight: match e.weight {
                                ElongatedWeight::Map => WeightDoc::Map,
                                ElongatedWeight::Projected => WeightDoc::Projected,
                            },
                        }),
                        active,
                        noise_covariance,
                    }
                })
                .collect(),
            layers: p
                .layers
                .iter()
                .map(|l| LayerDoc {
                    height: l.height,
                    cn2_fraction: l.cn2_fraction,
                    size: l.size,
                    spacing: l.spacing,
                    grid_origin: match l.origin {
                        GridOrigin::Centred => OriginDoc::Centred,
                        GridOrigin::NodeOnAxis => OriginDoc::NodeOnAxis,
                    },
                })
                .collect(),
            dms: p.dms.iter().map(|d| DmDoc { height: d.height, actuators: d.actuators, pitch: d.pitch }).collect(),
            mode,
            solver: SolverDoc {
                iterations: p.solver.iterations,
                alpha_scale,
                alpha,
                r0: p.solver.r0,
                wavelet: WaveletDoc(p.basis.wavelet),
                levels: LevelsDoc(p.basis.levels),
            },
            control: ControlDoc {
                loop_mode: match p.control.loop_mode {
                    LoopMode::Closed => LoopDoc::Closed,
                    LoopMode::Open => LoopDoc::Open,
                },
                gain: p.control.gain,
                remove_piston: p.control.remove_piston,
                leak: p.control.leak,
                delay: p.control.delay,
            },
            simulation: s.simulation.clone(),
        }
    }

    fn into_scenario(self) -> Result<Scenario, String> {
        let pair32 = |d: [f64; 2]| [f32_radians_from_arcsec(d[0]), f32_radians_from_arcsec(d[1])];
        let mut wfs = Vec::with_capacity(self.wfs.len());
        let mut rows = Vec::with_capacity(self.wfs.len());
        let mut covariances = Vec::with_capacity(self.wfs.len());
        for (i, mut w) in self.wfs.into_iter().enumerate() {
            rows.push(w.active.take());
            covariances.push(w.noise_covariance.take());
            let guide_star = match (w.guide_star, w.height) {
                (GuideStarKind::Laser, Some(height)) => GuideStar::Laser { height },
                (GuideStarKind::Laser, None) => {
                    return Err(format!("wfs[{}].height: missing; a laser guide star needs it (m)", i + 1))
                }
                (GuideStarKind::Natural, None) => GuideStar::Natural,
                (GuideStarKind::Natural, Some(_)) => {
                    return Err(format!(
                        "wfs[{}].height: is given for a natural guide star; accepted: only with guide_star = \"laser\"",
                        i + 1
                    ))
                }
            };
            wfs.push(Wfs {
                subapertures: w.subapertures,
                nodes_per_subaperture: w.nodes_per_subaperture,
                direction: pair32(w.direction_arcsec),
                guide_star,
                noise_sigma: w.noise_sigma,
                tip_tilt_blind: w.tip_tilt_blind,
                illumination_threshold: w.illumination_threshold,
                elongation: w.elongation.as_ref().map(|e| Elongation {
                    launch: e.launch,
                    sodium_thickness: e.sodium_thickness,
                    spot_size: f32_radians_from_arcsec(e.spot_size_arcsec),
                    weight: match e.weight {
                        WeightDoc::Map => ElongatedWeight::Map,
                        WeightDoc::Projected => ElongatedWeight::Projected,
                    },
                }),
            });
        }
        let m = self.mode;
        let fitting = match (m.kind, &m.directions_arcsec, &m.weights, m.fit_iterations) {
            (ModeKind::McaoFit, Some(ds), Some(weights), Some(iterations)) if m.direction_arcsec.is_none() => {
                Some(LeastSquaresFit {
                    directions: ds.iter().map(|&d| pair32(d)).collect(),
                    weights: weights.clone(),
                    iterations,
                })
            }
            (ModeKind::McaoFit, ..) => {
                return Err("mode: kind = \"mcao-fit\" needs directions_arcsec, weights and fit_iterations".into())
            }
            (_, _, None, None) => None,
            _ => return Err("mode: weights and fit_iterations are only for kind = \"mcao-fit\"".into()),
        };
        let mode = match (m.kind, m.direction_arcsec, m.directions_arcsec) {
            (ModeKind::McaoFit, _, _) => match fitting {
                Some(fit) => PresetMode::McaoFit(fit),
                None => {
                    return Err("mode: kind = \"mcao-fit\" needs directions_arcsec, weights and fit_iterations".into())
                }
            },
            (ModeKind::Mcao, None, None) => PresetMode::Mcao,
            (ModeKind::Mcao, _, _) => {
                return Err("mode: kind = \"mcao\" takes no direction_arcsec or directions_arcsec".into())
            }
            (ModeKind::Ltao, Some(d), None) => PresetMode::Ltao(pair32(d)),
            (ModeKind::Ltao, None, _) => {
                return Err("mode: kind = \"ltao\" needs direction_arcsec = [x, y] (arcsec)".into())
            }
            (ModeKind::Ltao, Some(_), Some(_)) => {
                return Err("mode: kind = \"ltao\" takes direction_arcsec, not directions_arcsec".into())
            }
            (ModeKind::Moao, None, Some(ds)) if !ds.is_empty() => {
                PresetMode::Moao(ds.into_iter().map(pair32).collect())
            }
            (ModeKind::Moao, None, _) => {
                return Err(
                    "mode: kind = \"moao\" needs directions_arcsec = [[x, y], ...] with one direction per mirror"
                        .into(),
                )
            }
            (ModeKind::Moao, Some(_), _) => {
                return Err("mode: kind = \"moao\" takes directions_arcsec, not direction_arcsec".into())
            }
        };
        let s = self.solver;
        let regularization = match (s.alpha_scale, s.alpha) {
            (Some(scale), None) => Regularization::Physical { scale },
            (None, Some(alpha)) => Regularization::Fixed(alpha),
            (Some(_), Some(_)) => return Err("solver: give exactly one of alpha_scale and alpha, not both".into()),
            (None, None) => return Err("solver: give one of alpha_scale (times the physical default) or alpha".into()),
        };
        let mut reconstructor = Preset {
            telescope: Telescope { diameter: self.telescope.diameter, obstruction: self.telescope.obstruction },
            wfs,
            layers: self
                .layers
                .into_iter()
                .map(|l| {
                    Layer::new(l.height, l.cn2_fraction, l.size, l.spacing).with_origin(match l.grid_origin {
                        OriginDoc::Centred => GridOrigin::Centred,
                        OriginDoc::NodeOnAxis => GridOrigin::NodeOnAxis,
                    })
                })
                .collect(),
            dms: self
                .dms
                .into_iter()
                .map(|d| Dm { height: d.height, actuators: d.actuators, pitch: d.pitch })
                .collect(),
            mode,
            basis: Basis { wavelet: s.wavelet.0, levels: s.levels.0 },
            solver: Solver { iterations: s.iterations, regularization, r0: s.r0 },
            control: Control {
                loop_mode: match self.control.loop_mode {
                    LoopDoc::Closed => LoopMode::Closed,
                    LoopDoc::Open => LoopMode::Open,
                },
                gain: self.control.gain,
                remove_piston: self.control.remove_piston,
                leak: self.control.leak,
                delay: self.control.delay,
            },
            subaperture_masks: None,
            noise_covariances: None,
        };
        reconstructor.subaperture_masks = given_masks(&reconstructor, &rows)?;
        reconstructor.noise_covariances = given_covariances(&reconstructor, &covariances)?;
        Ok(Scenario { reconstructor, simulation: self.simulation })
    }
}
