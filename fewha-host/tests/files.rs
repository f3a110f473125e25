//! Tests of the file formats and output helpers: scenario TOML, FITS, `.npy`, the output
//! directory, the summary, plots and telemetry.

use std::path::{Path, PathBuf};

use fewha_core::config::{Levels, LoopMode, Regularization, Wavelet};
use fewha_host::files::fits::{self, Card, ImageHdu, BLOCK, CARD};
use fewha_host::files::scenario::{from_table, from_toml, parse, to_table, to_toml};
use fewha_host::files::{npy, read_bounded, read_vector, Limit, OutputDir, Problem, TEMPORARY_PREFIX};
use fewha_host::output::summary::{ConfigurationSummary, FieldMeans, ProbeRecord, TimeStats};
use fewha_host::output::{self, Keep, Summary, Telemetry, TelemetryLayout};
use fewha_host::presets::{scenario, ARCSEC, SCENARIOS};

/// A fresh empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fewha-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

// ---- scenario TOML ----------------------------------------------------------------------

#[test]
fn every_builtin_scenario_round_trips_exactly() {
    for (name, _) in SCENARIOS {
        let s = scenario(name).unwrap();
        let text = to_toml(&s);
        let back = from_toml(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert!(back == s, "{name} does not round-trip");
        // And the text is a fixed point.
        assert_eq!(to_toml(&back), text, "{name}");
    }
}

#[test]
fn every_builtin_scenario_round_trips_as_a_table() {
    for (name, _) in SCENARIOS {
        let s = scenario(name).unwrap();
        let back = from_table(&to_table(&s)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(back == s, "{name} does not round-trip as a table");
    }
    // A table is checked as a file is: a gain out of range is named with its key.
    let mut table = to_table(&scenario("ltao-small").unwrap());
    table["control"]["gain"] = toml::Value::Float(1.5);
    let e = from_table(&table).expect_err("gain 1.5").to_string();
    assert!(e.contains("control.gain"), "{e}");
}

/// A scenario for the reconstructor alone (a host simulator's adapter): no `[simulation]`
/// table, which then takes the defaults of the key table.
#[test]
fn a_scenario_without_a_simulation_table_takes_the_defaults() {
    let text = ltao_text();
    let cut = text.find("[simulation]").expect("ltao-small writes a [simulation] table");
    let alone = from_toml(&text[..cut]).unwrap_or_else(|e| panic!("{e}\n{}", &text[..cut]));
    let full = scenario("ltao-small").unwrap();
    assert!(alone.reconstructor == full.reconstructor);
    assert!(alone.simulation == fewha_host::sim::settings::Simulation::default());
}

/// Given active-subaperture masks (a host simulator's valid subapertures): written as rows,
/// read back to the same scenario, checked with the key named; a sensor without its own
/// gets the pupil's.
#[test]
fn given_subaperture_masks_round_trip_and_are_checked() {
    let mut s = scenario("ltao-small").unwrap();
    let mut masks = s.reconstructor.measured_masks();
    let first = masks[0].iter().position(|&v| v == 1).unwrap();
    masks[0][first] = 0;
    s.reconstructor.subaperture_masks = Some(masks.concat());
    let text = to_toml(&s);
    assert!(text.contains("active = ["), "{text}");
    let back = from_toml(&text).unwrap_or_else(|e| panic!("{e}"));
    assert!(back == s);
    assert_eq!(back.reconstructor.active_masks()[0][first], 0);
    // Rows as lists of booleans (a numpy mask's tolist()) read the same.
    let mut table = to_table(&s);
    let bools: Vec<toml::Value> = masks[0]
        .chunks(16)
        .map(|row| toml::Value::Array(row.iter().map(|&v| toml::Value::Boolean(v == 1)).collect()))
        .collect();
    table["wfs"][0]["active"] = toml::Value::Array(bools);
    assert!(from_table(&table).unwrap() == s);
    // Only the first sensor gives one: the others take the pupil's.
    let only_first: String = {
        let mut seen = 0;
        text.lines()
            .filter(|l| {
                if l.starts_with("active = [") {
                    seen += 1;
                    seen == 1
                } else {
                    true
                }
            })
            .map(|l| format!("{l}\n"))
            .collect()
    };
    assert!(from_toml(&only_first).unwrap() == s);
    // Wrong shapes and values name the key.
    let e = toml_error(&text.replacen("active = [\"", "active = [\"1\", \"", 1));
    assert!(e.contains("wfs[1].active") && e.contains("16 rows"), "{e}");
    let e = toml_error(&text.replacen("active = [\"0", "active = [\"2", 1));
    assert!(e.contains("wfs[1].active") && e.contains("0 (unused) or 1"), "{e}");
    let dark = format!("active = [{}]", vec!["\"0000000000000000\""; 16].join(", "));
    let first_line = text.lines().find(|l| l.starts_with("active = [")).unwrap();
    let e = toml_error(&text.replacen(first_line, &dark, 1));
    assert!(e.contains("wfs[1].active") && e.contains("no active subaperture"), "{e}");
}

#[test]
fn given_noise_covariances_round_trip_and_are_checked() {
    let mut s = scenario("ltao-small").unwrap();
    let wfs = s.reconstructor.wfs.clone();
    let mut all = Vec::new();
    for (g, w) in wfs.iter().enumerate() {
        let n = w.subapertures as usize * w.subapertures as usize;
        all.extend((0..n).flat_map(|i| [(g + 1) as f32 * 0.5 + i as f32 * 0.01, 0.125, 2.0]));
    }
    s.reconstructor.noise_covariances = Some(all.clone());
    let text = to_toml(&s);
    assert!(text.contains("noise_covariance = [["), "{text}");
    let back = from_toml(&text).unwrap_or_else(|e| panic!("{e}"));
    assert!(back == s);
    // Rows of triples (a numpy (n_s, n_s, 3) array's tolist()) read the same.
    let mut table = to_table(&s);
    let ns = wfs[0].subapertures as usize;
    let rows: Vec<toml::Value> = all[..3 * ns * ns]
        .chunks(3 * ns)
        .map(|row| {
            toml::Value::Array(
                row.chunks(3)
                    .map(|t| toml::Value::Array(t.iter().map(|&v| toml::Value::Float(v as f64)).collect()))
                    .collect(),
            )
        })
        .collect();
    table["wfs"][0]["noise_covariance"] = toml::Value::Array(rows);
    assert!(from_table(&table).unwrap() == s);
    // A sensor without them is weighted by its noise_sigma: sigma^2 on both axes.
    table["wfs"][1].as_table_mut().unwrap().remove("noise_covariance");
    let partial = from_table(&table).unwrap();
    let sigma2 = wfs[1].noise_sigma * wfs[1].noise_sigma;
    let pc = partial.reconstructor.config();
    let second = pc.noise_covariance_of(partial.reconstructor.noise_covariances.as_ref().unwrap(), 1);
    assert_eq!(&second[..3], &[sigma2, 0.0, sigma2]);
    // Wrong length or values name the key.
    let one = toml::Value::Array(vec![toml::Value::Array(vec![1.0.into(), 0.0.into(), 1.0.into()])]);
    table["wfs"][1].as_table_mut().unwrap().insert("noise_covariance".into(), one);
    let e = from_table(&table).expect_err("refused").to_string();
    assert!(e.contains("wfs[2].noise_covariance") && e.contains("triples"), "{e}");
    let e = toml_error(&text.replacen("noise_covariance = [[0.5,", "noise_covariance = [[-0.5,", 1));
    assert!(e.contains("wfs[1].noise_covariance") && e.contains("positive definite"), "{e}");
}

/// The variants round-trip through `parse` (the schema, without the range checks: the MOAO
/// directions here do not match the mirrors, which `from_toml` refuses).
#[test]
fn variants_round_trip() {
    let mut s = scenario("maory").unwrap();
    s.reconstructor.mode =
        fewha_host::presets::PresetMode::Moao(vec![[(10.0 * ARCSEC) as f32, (-5.0 * ARCSEC) as f32], [0.0, 1e-4]]);
    s.reconstructor.solver.regularization = Regularization::Fixed(3.5e-3);
    s.reconstructor.basis.levels = Levels::Fixed(3);
    s.reconstructor.basis.wavelet = Wavelet::Db1;
    s.reconstructor.control.loop_mode = LoopMode::Open;
    s.simulation.seed = i64::MAX as u64;
    // Values made in the file's units read back exactly.
    s.simulation.wavelengths = vec![1.65 / 1e6];
    s.simulation.lgs_jitter = 0.0;
    s.simulation.probes = vec![[2.5 * ARCSEC, -7.0 * ARCSEC]];
    let text = to_toml(&s);
    assert!(text.contains("kind = \"moao\""), "{text}");
    assert!(text.contains("alpha = 0.0035"), "{text}");
    assert!(text.contains("levels = 3"), "{text}");
    assert!(text.contains("loop = \"open\""), "{text}");
    assert!(text.contains("wavelengths_um = [1.65]"), "{text}");
    assert!(text.contains("probes_arcsec = [[2.5, -7.0]]"), "{text}");
    assert!(text.contains("seed = 9223372036854775807"), "{text}");
    assert!(parse(&text).unwrap() == s);
    // Several wavelengths are a list; the atmosphere's name travels with it.
    s.simulation.wavelengths = fewha_host::sim::settings::K_H_J.to_vec();
    s.simulation.atmosphere.name = "a test profile".into();
    let text = to_toml(&s);
    assert!(text.contains("wavelengths_um = [2.2, 1.65, 1.25]"), "{text}");
    assert!(text.contains("name = \"a test profile\""), "{text}");
    assert!(parse(&text).unwrap() == s);
    // Older files give one wavelength as `wavelength_um = W`: read as `wavelengths_um = [W]`,
    // and not beside a `wavelengths_um`.
    let one = text.replacen("wavelengths_um = [2.2, 1.65, 1.25]", "wavelength_um = 1.25", 1);
    assert_eq!(parse(&one).unwrap().simulation.wavelengths, vec![1.25 / 1e6]);
    let both = text.replacen("wavelengths_um", "wavelength_um = 2.2\nwavelengths_um", 1);
    assert!(parse(&both).is_err_and(|e| e.to_string().contains("duplicate field `wavelengths_um`")));
}

/// The distance in ulps of two finite f64 of the same sign.
fn ulps(a: f64, b: f64) -> u64 {
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
}

#[test]
fn any_direction_round_trips() {
    // f32 directions (sensors, LTAO/MOAO) round-trip exactly through arcsec; f64 ones
    // (probes, jitter, wind direction, wavelength) exactly or, for values no decimal in the
    // file's unit maps back to, within 1 ulp.
    let mut s = scenario("ltao-small").unwrap();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    s.reconstructor.wfs.truncate(1);
    s.simulation.probes.clear();
    s.simulation.atmosphere.layers.truncate(1);
    s.simulation.atmosphere.layers[0].fraction = 1.0;
    for _ in 0..500 {
        let r = (next() - 0.5) * 2e-3;
        s.reconstructor.wfs[0].direction = [r as f32, (r * next()) as f32];
        s.reconstructor.mode = fewha_host::presets::PresetMode::Ltao([(r * 0.3) as f32, -(r as f32)]);
        s.simulation.probes = vec![[r, -r * next()]];
        s.simulation.lgs_jitter = r.abs();
        s.simulation.wavelengths = vec![1e-6 * (0.5 + 2.0 * next())];
        s.simulation.atmosphere.layers[0].wind_direction = 6.2 * next();
        // `parse`: the jitter here reaches 200 arcsec, beyond the checked range.
        let back = parse(&to_toml(&s)).unwrap();
        assert!(back.reconstructor == s.reconstructor);
        let (a, b) = (&back.simulation, &s.simulation);
        assert!(ulps(a.probes[0][0], b.probes[0][0]) <= 1 && ulps(a.probes[0][1], b.probes[0][1]) <= 1);
        assert!(ulps(a.lgs_jitter, b.lgs_jitter) <= 1);
        assert!(ulps(a.wavelength(), b.wavelength()) <= 1);
        let (wa, wb) = (a.atmosphere.layers[0].wind_direction, b.atmosphere.layers[0].wind_direction);
        assert!(ulps(wa, wb) <= 1, "{wa} {wb}");
    }
}

fn ltao_text() -> String {
    to_toml(&scenario("ltao-small").unwrap())
}

fn toml_error(text: &str) -> String {
    let e = from_toml(text).expect_err("should not parse");
    e.to_string()
}

#[test]
fn unknown_key_is_named() {
    let text = ltao_text().replacen("obstruction = 0.14", "obstruction = 0.14\ncolour = \"red\"", 1);
    let e = toml_error(&text);
    assert!(e.contains("colour"), "{e}");
    assert!(e.contains("unknown field"), "{e}");
    let text = ltao_text().replacen("seed = 1", "seed = 1\nseeds = 2", 1);
    assert!(toml_error(&text).contains("seeds"));
}

#[test]
fn malformed_toml_has_a_line_number() {
    let text = ltao_text();
    let line = text.lines().position(|l| l.starts_with("obstruction")).unwrap() + 1;
    let e = toml_error(&text.replacen("obstruction = 0.14", "obstruction = = 0.14", 1));
    assert!(e.contains(&format!("line {line}")), "{e}");
    assert!(e.contains("column"), "{e}");
}

/// Every TOML error is one line, `TOML parse error at line L, column C: MESSAGE` (the CLI's
/// errors are `fewha: PATH: MESSAGE`, one line): an empty file, a syntax error after a
/// multi-byte character, and a schema error.
#[test]
fn toml_errors_are_one_line_with_the_position() {
    for (text, expected) in [
        ("", "TOML parse error at line 1, column 1: missing field `telescope`"),
        ("\n\n", "TOML parse error at line 1, column 1: missing field `telescope`"),
        ("a = 1\nb = \"\u{e9}\u{e9}\" = 2\n", "TOML parse error at line 2, column 10: "),
    ] {
        let e = toml_error(text);
        assert!(e.starts_with(expected), "{e:?}");
        assert_eq!(e.lines().count(), 1, "{e:?}");
    }
    let e = toml_error(&ltao_text().replacen("gain = 0.5\n", "gain = \"high\"\n", 1));
    assert_eq!(e.lines().count(), 1, "{e:?}");
}

#[test]
fn missing_field_is_named() {
    let e = toml_error(&ltao_text().replacen("gain = 0.5\n", "", 1));
    assert!(e.contains("missing field") && e.contains("gain"), "{e}");
    let e = toml_error(&ltao_text().replacen(
        "[control]\nloop = \"closed\"\ngain = 0.5\nremove_piston = true\nleak = 0.0\ndelay = 2\n",
        "",
        1,
    ));
    assert!(e.contains("control"), "{e}");
}

#[test]
fn wrong_type_and_variant_are_explained() {
    let e = toml_error(&ltao_text().replacen("wavelet = \"db3\"", "wavelet = \"db7\"", 1));
    assert!(e.contains("db7") && e.contains("db4"), "{e}");
    let e = toml_error(&ltao_text().replacen("levels = \"full\"", "levels = \"most\"", 1));
    assert!(e.contains("most") && e.contains("full"), "{e}");
    let e = toml_error(&ltao_text().replacen("steps = 300", "steps = -3", 1));
    assert!(e.contains("steps") || e.contains("-3"), "{e}");
}

#[test]
fn structural_checks() {
    let structure = |text: &str| match from_toml(text) {
        Err(e) => match e.problem() {
            Problem::Structure(m) => m.clone(),
            other => panic!("not a structural error: {other}"),
        },
        Ok(_) => panic!("should not parse"),
    };
    let both = ltao_text().replacen("alpha_scale = 1.0", "alpha_scale = 1.0\nalpha = 2.0", 1);
    let m = structure(&both);
    assert!(m.contains("alpha_scale") && m.contains("alpha") && m.contains("solver"), "{m}");
    let neither = ltao_text().replacen("alpha_scale = 1.0\n", "", 1);
    assert!(structure(&neither).contains("alpha"));
    let no_height = ltao_text().replacen("height = 90000.0\n", "", 1);
    let m = structure(&no_height);
    assert!(m.contains("height") && m.contains("wfs"), "{m}");
    let natural_height = ltao_text().replacen("guide_star = \"natural\"", "guide_star = \"natural\"\nheight = 1.0", 1);
    assert!(structure(&natural_height).contains("height"));
    let ltao_without = ltao_text().replacen("direction_arcsec = [0.0, 0.0]\n", "", 1);
    assert!(structure(&ltao_without).contains("direction_arcsec"));
    let moao_empty = ltao_text().replacen(
        "kind = \"ltao\"\ndirection_arcsec = [0.0, 0.0]",
        "kind = \"moao\"\ndirections_arcsec = []",
        1,
    );
    assert!(structure(&moao_empty).contains("moao"));
}

#[test]
fn scenario_file_errors_name_the_file() {
    let dir = scratch("scenario-file");
    let path = dir.join("bad.toml");
    std::fs::write(&path, "[telescope]\ndiameter = 1.0\n").unwrap();
    let e = fewha_host::files::scenario::read_file(&path).unwrap_err();
    assert_eq!(e.path(), Some(path.as_path()));
    assert!(e.to_string().starts_with(&path.display().to_string()), "{e}");
    let missing = fewha_host::files::scenario::read_file(dir.join("absent.toml")).unwrap_err();
    assert!(matches!(missing.problem(), Problem::Io { .. }), "{missing}");
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- FITS ---------------------------------------------------------------------------------

fn header_cards(bytes: &[u8], start: usize) -> Vec<String> {
    let mut cards = Vec::new();
    let mut at = start;
    loop {
        let card = std::str::from_utf8(&bytes[at..at + CARD]).unwrap().to_string();
        at += CARD;
        let end = card.starts_with("END ");
        cards.push(card);
        if end {
            return cards;
        }
    }
}

#[test]
fn fits_block_structure_and_round_trip() {
    let a: Vec<f32> = (0..6).map(|i| i as f32 * 0.5 - 1.0).collect();
    let b: Vec<f32> = (0..24).map(|i| (i as f32).sin()).collect();
    let images = [
        ImageHdu::f32("FLAT", &[6], &a).unit("nm").card(Card::new("GAIN", 0.5f32, "loop gain")),
        ImageHdu::f32("CUBE", &[2, 3, 4], &b).card(Card::comment("a comment")),
    ];
    let bytes =
        fits::to_bytes(&[Card::new("RUN", "it's", "quoted"), Card::history("made by a test")], &images).unwrap();
    assert_eq!(bytes.len() % BLOCK, 0);
    // Primary: one header block, no data.
    let primary = header_cards(&bytes, 0);
    let keys: Vec<&str> = primary.iter().map(|c| c[..8].trim_end()).collect();
    assert_eq!(&keys[..4], &["SIMPLE", "BITPIX", "NAXIS", "EXTEND"]);
    assert_eq!(&primary[0][..30], "SIMPLE  =                    T");
    assert!(primary.iter().any(|c| c.starts_with("RUN     = 'it''s   '")), "{primary:?}");
    assert!(primary.iter().all(|c| c.len() == CARD));
    // The rest of the primary block is blank.
    assert!(bytes[primary.len() * CARD..BLOCK].iter().all(|&b| b == b' '));
    // First extension at the next block, mandatory keywords in order.
    let ext = header_cards(&bytes, BLOCK);
    let keys: Vec<&str> = ext.iter().map(|c| c[..8].trim_end()).collect();
    assert_eq!(&keys[..7], &["XTENSION", "BITPIX", "NAXIS", "NAXIS1", "PCOUNT", "GCOUNT", "EXTNAME"]);
    assert_eq!(&ext[0][..20], "XTENSION= 'IMAGE   '");
    assert_eq!(&ext[1][..30], "BITPIX  =                  -32");
    assert!(ext.iter().any(|c| c.starts_with("BUNIT   = 'nm      '")));
    assert!(ext.iter().any(|c| c.starts_with("GAIN    =                  0.5 / loop gain")));
    // Data: big-endian f32 at the block after the header.
    let data = 2 * BLOCK;
    assert_eq!(&bytes[data..data + 4], &(-1.0f32).to_be_bytes());
    assert_eq!(&bytes[data + 4..data + 8], &(-0.5f32).to_be_bytes());
    assert!(bytes[data + 24..3 * BLOCK].iter().all(|&b| b == 0), "data padded with zeros");
    // Second extension: NAXIS1 is the fastest axis (the last of the shape).
    let ext2 = header_cards(&bytes, 3 * BLOCK);
    let naxis = &ext2[2..6];
    assert!(naxis[0].starts_with("NAXIS   =                    3"));
    assert!(naxis[1].starts_with("NAXIS1  =                    4"));
    assert!(naxis[2].starts_with("NAXIS2  =                    3"));
    assert!(naxis[3].starts_with("NAXIS3  =                    2"));

    // Read back: the first image HDU (extension 1 here, the primary being empty).
    let image = fits::read_first_image(&bytes).unwrap();
    assert_eq!(image.hdu, 1);
    assert_eq!(image.shape, vec![6]);
    assert_eq!(image.data, a.iter().map(|&v| v as f64).collect::<Vec<_>>());
    assert_eq!(image.keyword("EXTNAME"), Some("FLAT"));
    assert_eq!(image.keyword("BUNIT"), Some("nm"));

    // Only the cube, to read a 3-D shape back.
    let cube = fits::to_bytes(&[], &[ImageHdu::f32("CUBE", &[2, 3, 4], &b)]).unwrap();
    let image = fits::read_first_image(&cube).unwrap();
    assert_eq!(image.shape, vec![2, 3, 4]);
    assert_eq!(image.data, b.iter().map(|&v| v as f64).collect::<Vec<_>>());
    let m: Vec<f32> = (0..12).map(|i| i as f32).collect();
    let image = fits::read_first_image(&fits::to_bytes(&[], &[ImageHdu::f32("M", &[3, 4], &m)]).unwrap()).unwrap();
    assert_eq!(image.shape, vec![3, 4]);
    assert_eq!(image.data[4 + 1], 5.0, "row-major: [1][1] is element 5");
}

#[test]
fn fits_rejects_bad_cards_and_shapes() {
    let a = [1.0f32; 4];
    assert!(fits::to_bytes(&[], &[ImageHdu::f32("A", &[3], &a)]).is_err(), "shape mismatch");
    assert!(fits::to_bytes(&[Card::new("lower", 1i64, "")], &[]).is_err(), "lower-case keyword");
    assert!(fits::to_bytes(&[Card::new("TOOLONGKEY", 1i64, "")], &[]).is_err());
    assert!(fits::to_bytes(&[Card::new("NAXIS2", 1i64, "")], &[]).is_err(), "reserved keyword");
    assert!(fits::to_bytes(&[Card::new("X", f64::NAN, "")], &[]).is_err(), "NaN value");
    assert!(fits::to_bytes(&[Card::new("X", "é", "")], &[]).is_err(), "non-ASCII");
}

/// A header block from cards written by hand (each padded to 80 characters).
fn hand_header(cards: &[&str]) -> Vec<u8> {
    let mut out = Vec::new();
    for c in cards.iter().chain(std::iter::once(&"END")) {
        let mut card = c.as_bytes().to_vec();
        card.resize(CARD, b' ');
        out.extend_from_slice(&card);
    }
    let n = out.len().div_ceil(BLOCK) * BLOCK;
    out.resize(n, b' ');
    out
}

fn pad(mut data: Vec<u8>) -> Vec<u8> {
    let n = data.len().div_ceil(BLOCK) * BLOCK;
    data.resize(n, 0);
    data
}

#[test]
fn fits_reads_integer_and_double_primary_images() {
    // BITPIX 16 with BZERO (unsigned 16-bit) and a BLANK.
    let mut bytes = hand_header(&[
        "SIMPLE  =                    T",
        "BITPIX  =                   16",
        "NAXIS   =                    2",
        "NAXIS1  =                    3",
        "NAXIS2  =                    2",
        "BZERO   =              32768.0",
        "BLANK   =                   -1",
    ]);
    let raw: [i16; 6] = [-32768, 0, 1, 32767, -1, 5];
    bytes.extend(pad(raw.iter().flat_map(|v| v.to_be_bytes()).collect()));
    let image = fits::read_first_image(&bytes).unwrap();
    assert_eq!(image.hdu, 0);
    assert_eq!(image.bitpix, 16);
    assert_eq!(image.shape, vec![2, 3]);
    assert_eq!(&image.data[..4], &[0.0, 32768.0, 32769.0, 65535.0]);
    assert!(image.data[4].is_nan(), "BLANK reads as NaN");
    assert_eq!(image.data[5], 32773.0);

    // BITPIX 32 with BSCALE.
    let mut bytes = hand_header(&[
        "SIMPLE  =                    T",
        "BITPIX  =                   32",
        "NAXIS   =                    1",
        "NAXIS1  =                    3",
        "BSCALE  =                 0.5D0",
    ]);
    bytes.extend(pad([7i32, -8, 1 << 30].iter().flat_map(|v| v.to_be_bytes()).collect()));
    let image = fits::read_first_image(&bytes).unwrap();
    assert_eq!(image.data, vec![3.5, -4.0, (1u64 << 29) as f64]);

    // BITPIX -64 in the primary HDU.
    let mut bytes = hand_header(&[
        "SIMPLE  =                    T",
        "BITPIX  =                  -64",
        "NAXIS   =                    1",
        "NAXIS1  =                    2",
    ]);
    bytes.extend(pad([std::f64::consts::PI, -1e300].iter().flat_map(|v| v.to_be_bytes()).collect()));
    let image = fits::read_first_image(&bytes).unwrap();
    assert_eq!(image.data, vec![std::f64::consts::PI, -1e300]);

    // f64 and i32 images written by the writer read back exactly.
    let d = [1.0 / 3.0, -2.5e-17];
    let i = [i32::MIN, 0, i32::MAX];
    let bytes = fits::to_bytes(&[], &[ImageHdu::f64("D", &[2], &d), ImageHdu::i32("I", &[3], &i)]).unwrap();
    assert_eq!(fits::read_first_image(&bytes).unwrap().data, d.to_vec());
}

#[test]
fn fits_errors() {
    let a: Vec<f32> = (0..2000).map(|i| i as f32).collect();
    let bytes = fits::to_bytes(&[], &[ImageHdu::f32("A", &[2000], &a)]).unwrap();
    // Cut inside the data.
    let e = fits::read_first_image(&bytes[..2 * BLOCK + 100]).unwrap_err();
    assert!(matches!(e.problem(), Problem::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("truncated"), "{e}");
    // Cut inside a header (no END).
    let e = fits::read_first_image(&bytes[..BLOCK + 400]).unwrap_err();
    assert!(matches!(e.problem(), Problem::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("END"), "{e}");
    // Empty, and not FITS at all.
    assert!(fits::read_first_image(&[]).is_err());
    let e = fits::read_first_image(&hand_header(&["HELLO   = 1"])).unwrap_err();
    assert!(matches!(e.problem(), Problem::Format(_)), "{e}");
    // Mandatory keywords out of order.
    let e = fits::read_first_image(&hand_header(&[
        "SIMPLE  =                    T",
        "NAXIS   =                    0",
        "BITPIX  =                    8",
    ]))
    .unwrap_err();
    assert!(e.to_string().contains("BITPIX"), "{e}");
    // Unsupported BITPIX.
    let mut bytes = hand_header(&[
        "SIMPLE  =                    T",
        "BITPIX  =                    8",
        "NAXIS   =                    1",
        "NAXIS1  =                    4",
    ]);
    bytes.extend(pad(vec![1, 2, 3, 4]));
    let e = fits::read_first_image(&bytes).unwrap_err();
    assert!(matches!(e.problem(), Problem::Unsupported(_)), "{e}");
    assert!(e.to_string().contains("BITPIX"), "{e}");
    // No image anywhere.
    let e = fits::read_first_image(&fits::to_bytes(&[], &[]).unwrap()).unwrap_err();
    assert!(matches!(e.problem(), Problem::Unsupported(_)), "{e}");
}

// ---- npy ----------------------------------------------------------------------------------

/// A version 1.0 `.npy` file written by hand: magic, version, header length, the header
/// dictionary padded with spaces and a newline to a multiple of 64 bytes, then the data.
fn npy_file(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
        if fortran { "True" } else { "False" }
    );
    let mut header = dict.into_bytes();
    let total = (10 + header.len() + 1).div_ceil(64) * 64;
    header.resize(total - 10 - 1, b' ');
    header.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(data);
    out
}

#[test]
fn npy_reads_f32_and_f64_in_both_byte_orders() {
    let values = [1.5f64, -2.25, 1e-3, 7.0];
    let le32: Vec<u8> = values.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect();
    let be32: Vec<u8> = values.iter().flat_map(|&v| (v as f32).to_be_bytes()).collect();
    let le64: Vec<u8> = values.iter().flat_map(|&v| v.to_le_bytes()).collect();
    let be64: Vec<u8> = values.iter().flat_map(|&v| v.to_be_bytes()).collect();
    let f32s: Vec<f64> = values.iter().map(|&v| v as f32 as f64).collect();
    for (descr, data, expected) in [
        ("<f4", &le32, &f32s),
        (">f4", &be32, &f32s),
        ("<f8", &le64, &values.to_vec()),
        (">f8", &be64, &values.to_vec()),
    ] {
        let file = npy_file(descr, false, "(4,)", data);
        assert_eq!((file.len() - data.len()) % 64, 0);
        let a = npy::read(&file).unwrap();
        assert_eq!(&a.data, expected, "{descr}");
        assert_eq!(a.shape, vec![4]);
    }
    // 2-D, C and Fortran order give the same row-major values.
    let c = npy::read(&npy_file("<f8", false, "(2, 2)", &le64)).unwrap();
    assert_eq!(c.shape, vec![2, 2]);
    assert_eq!(c.data, values.to_vec());
    let f = npy::read(&npy_file("<f8", true, "(2, 2)", &le64)).unwrap();
    assert_eq!(f.data, vec![values[0], values[2], values[1], values[3]]);
    // A scalar.
    let s = npy::read(&npy_file("<f8", false, "()", &le64[..8])).unwrap();
    assert_eq!((s.data, s.shape), (vec![1.5], vec![]));
}

#[test]
fn npy_errors() {
    let e = npy::read(&npy_file("<i4", false, "(2,)", &[0; 8])).unwrap_err();
    assert!(matches!(e.problem(), Problem::Unsupported(_)), "{e}");
    assert!(e.to_string().contains("<i4") && e.to_string().contains("float32"), "{e}");
    let e = npy::read(&npy_file("<f8", false, "(3,)", &[0; 16])).unwrap_err();
    assert!(matches!(e.problem(), Problem::Truncated { .. }), "{e}");
    let file = npy_file("<f8", false, "(3,)", &[0; 24]);
    assert!(npy::read(&file[..40]).is_err(), "header cut");
    assert!(npy::read(b"NOTNUMPY").is_err());
    let e = npy::read(&npy_file("<f8", false, "[3]", &[0; 24])).unwrap_err();
    assert!(matches!(e.problem(), Problem::Format(_)), "{e}");
}

#[test]
fn npy_nesting_rank_and_header_length_are_bounded() {
    let nested = |depth: usize| {
        let shape = format!("{}1{}", "(".repeat(depth), ",)".repeat(depth));
        npy::read(&npy_file("<f4", false, &shape, &[0; 4])).unwrap_err().to_string()
    };
    // 16 levels parse (and are refused as a shape of tuples); 17 hit the bound.
    assert!(nested(16).ends_with("shape entries must be integers"), "{}", nested(16));
    assert!(nested(17).contains("tuples nested more than 16 deep"), "{}", nested(17));
    assert!(nested(5000).contains("tuples nested more than 16 deep"), "a deep header is refused, not a stack overflow");
    let shape = |rank: usize| format!("({})", "1, ".repeat(rank));
    assert_eq!(npy::read(&npy_file("<f4", false, &shape(64), &[0; 4])).unwrap().shape, vec![1; 64]);
    let e = npy::read(&npy_file("<f4", false, &shape(65), &[0; 4])).unwrap_err();
    assert!(e.to_string().ends_with("a shape of 65 axes, more than NumPy's 64"), "{e}");
    // A header past the bound, and the quoted header of a message cut to 200 characters.
    let mut file = b"\x93NUMPY\x02\x00".to_vec();
    file.extend_from_slice(&(npy::MAX_HEADER as u32 + 1).to_le_bytes());
    file.resize(file.len() + npy::MAX_HEADER + 1, b' ');
    let e = npy::read(&file).unwrap_err();
    assert!(e.to_string().contains("a .npy header of 65537 bytes, more than 65536"), "{e}");
    let long = "y".repeat(10_000);
    for e in [
        npy::read(&npy_file("<f4", false, &format!("(1,) '{long}'"), &[0; 4])).unwrap_err(),
        npy::read(&npy_file(&long, false, "(1,)", &[0; 4])).unwrap_err(),
    ] {
        assert!(e.to_string().len() < 400, "the message quotes the whole header: {} bytes", e.to_string().len());
    }
}

#[test]
fn fits_header_sizes_are_checked_before_use() {
    let primary = |bitpix: &str, axes: &[&str]| {
        let mut cards = vec!["SIMPLE  =                    T".to_string(), format!("BITPIX  = {bitpix:>20}")];
        cards.push(format!("NAXIS   = {:>20}", axes.len()));
        for (i, n) in axes.iter().enumerate() {
            cards.push(format!("{:<8}= {n:>20}", format!("NAXIS{}", i + 1)));
        }
        hand_header(&cards.iter().map(String::as_str).collect::<Vec<_>>())
    };
    for (bitpix, axes) in
        [("-32", &["4611686018427387904"][..]), ("-64", &["2305843009213693952"]), ("8", &["4294967296", "4294967296"])]
    {
        let e = fits::read_first_image(&primary(bitpix, axes)).unwrap_err();
        assert!(e.to_string().ends_with("overflows"), "{bitpix} {axes:?}: {e}");
    }
    let e = fits::read_first_image(&primary("16", &["4611686018427387904"])).unwrap_err();
    assert!(matches!(e.problem(), Problem::Truncated { needed: 9223372036854775808, available: 0, .. }), "{e}");
    // An image extension must have GCOUNT = 1 and PCOUNT = 0.
    let mut file = fits::to_bytes(&[], &[]).unwrap();
    file.extend(hand_header(&[
        "XTENSION= 'IMAGE   '",
        "BITPIX  =                  -32",
        "NAXIS   =                    2",
        "NAXIS1  =                    2",
        "NAXIS2  =  2305843009213693952",
        "PCOUNT  =                    0",
        "GCOUNT  =                    0",
    ]));
    let e = fits::read_first_image(&file).unwrap_err();
    assert!(e.to_string().ends_with("an IMAGE extension needs PCOUNT = 0 and GCOUNT = 1, not 0 and 0"), "{e}");
    // A header of more cards than the bound, without END.
    let mut endless = hand_header(&["SIMPLE  =                    T"]);
    endless.truncate(CARD);
    for _ in 0..fits::MAX_HEADER_CARDS {
        endless.extend_from_slice(format!("{:<80}", "COMMENT").as_bytes());
    }
    let e = fits::read_first_image(&endless).unwrap_err();
    assert!(e.to_string().contains("more than 65536 cards"), "{e}");
    // The first card decides whether a stream is read on.
    assert!(fits::check_start(&[0; 80]).is_err());
    assert!(fits::check_start(&hand_header(&["SIMPLE  =                    T"])[..80]).is_ok());
    assert!(fits::check_start(b"SIMP").is_ok(), "a start too short to judge passes");
    assert!(npy::check_start(b"\x93NUM").is_ok() && npy::check_start(b"\x93NUMPX").is_err());
}

#[test]
fn read_bounded_refuses_beyond_the_limit_by_size_or_by_reading() {
    let dir = scratch("read-bounded");
    let limit = Limit { bytes: 1000, what: "a test file" };
    let at_limit = dir.join("at-limit");
    std::fs::write(&at_limit, [7u8; 1000]).unwrap();
    assert_eq!(read_bounded(&at_limit, limit).unwrap(), vec![7u8; 1000]);
    let over = dir.join("over");
    std::fs::write(&over, [7u8; 1001]).unwrap();
    let e = read_bounded(&over, limit).unwrap_err();
    assert!(matches!(e.problem(), Problem::TooLarge { size: Some(1001), limit: 1000, .. }), "{e}");
    assert_eq!(e.to_string(), format!("{}: 1001 bytes, more than 1000 bytes: not a test file", over.display()));
    let e = read_bounded("/dev/zero", limit).unwrap_err();
    assert_eq!(e.to_string(), "/dev/zero: more than 1000 bytes: not a test file");
    assert!(read_bounded("/dev/null", limit).unwrap().is_empty(), "a device that ends is read");
    let e = read_bounded(&dir, limit).unwrap_err();
    assert!(matches!(e.problem(), Problem::Io { .. }), "a directory: {e}");
    let e = read_bounded("/dev/zero", fewha_host::files::SCENARIO_FILE).unwrap_err();
    assert_eq!(e.to_string(), "/dev/zero: more than 4 MiB: not a scenario file");
}

#[test]
fn read_vector_dispatches_on_the_extension() {
    let dir = scratch("read-vector");
    let values = [0.25f32, 4.0, -1.0];
    let fits_bytes = fits::to_bytes(&[], &[ImageHdu::f32("V", &[3], &values)]).unwrap();
    let npy_bytes = npy_file("<f4", false, "(3,)", &values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>());
    let expected: Vec<f64> = values.iter().map(|&v| v as f64).collect();
    for (name, bytes) in
        [("a.fits", &fits_bytes), ("b.FIT", &fits_bytes), ("c.fts", &fits_bytes), ("d.npy", &npy_bytes)]
    {
        std::fs::write(dir.join(name), bytes).unwrap();
        let (data, shape) = read_vector(dir.join(name)).unwrap();
        assert_eq!((data, shape), (expected.clone(), vec![3]), "{name}");
    }
    let e = read_vector(dir.join("e.txt")).unwrap_err();
    assert!(e.to_string().contains(".npy"), "{e}");
    // A wrong-format file names the file.
    std::fs::write(dir.join("f.npy"), &fits_bytes).unwrap();
    let e = read_vector(dir.join("f.npy")).unwrap_err();
    assert!(e.to_string().contains("f.npy"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- output directory ---------------------------------------------------------------------

#[test]
fn output_dir_refuses_unwritable_paths() {
    let dir = scratch("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let e = OutputDir::create(file.join("out")).unwrap_err();
    assert!(matches!(e.problem(), Problem::NotWritable(_)), "{e}");
    assert!(e.to_string().contains("a-file"), "{e}");
    let e = OutputDir::create(&file).unwrap_err();
    assert!(e.to_string().contains("not a directory"), "{e}");
    if Path::new("/proc/self").exists() {
        let e = OutputDir::create("/proc/fewha-output").unwrap_err();
        assert!(matches!(e.problem(), Problem::NotWritable(_)), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn output_dir_writes_atomically() {
    let root = scratch("atomic");
    let out = OutputDir::create(root.join("nested/out")).unwrap();
    assert!(entries(out.path()).is_empty(), "the probe file is removed");
    let path = out.write("a.txt", b"first").unwrap();
    assert_eq!(path, out.file("a.txt"));
    out.write("a.txt", b"second").unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"second");
    // A failing writer leaves neither the file nor a temporary one.
    let e = out.write_with("b.txt", |w| {
        w.write_all(b"half")?;
        Err(std::io::Error::other("disk on fire"))
    });
    assert!(e.is_err());
    assert_eq!(entries(out.path()), vec!["a.txt".to_string()]);
    // Names with directories are refused.
    assert!(out.write("../escape", b"x").is_err());
    assert!(out.write("", b"x").is_err());
    assert!(!entries(out.path()).iter().any(|n| n.starts_with(TEMPORARY_PREFIX)));
    std::fs::remove_dir_all(&root).unwrap();
}

// ---- summary, plots, telemetry ------------------------------------------------------------

fn probe(x: f64, y: f64, strehl: f64) -> ProbeRecord {
    ProbeRecord {
        direction_arcsec: [x, y],
        strehl,
        rms_nm: 200.0 * (1.0 - strehl),
        uncorrected_strehl: 0.01,
        uncorrected_rms_nm: 900.0,
        tip_tilt_rms_nm: 40.0,
        tip_tilt_jitter_mas: 0.5,
        tip_tilt_removed_rms_nm: 150.0,
        uncorrected_tip_tilt_rms_nm: 600.0,
        uncorrected_tip_tilt_removed_rms_nm: 670.0,
        psf_strehl: None,
        strehl_by_wavelength: vec![strehl, strehl * 0.8],
        uncorrected_strehl_by_wavelength: vec![0.01, 0.005],
        psf: Vec::new(),
        zernike_order_rms_nm: vec![40.0, 20.0],
        uncorrected_zernike_order_rms_nm: vec![400.0, 200.0],
    }
}

#[test]
fn summary_json_round_trips() {
    let s = scenario("ltao-small").unwrap();
    let configuration = ConfigurationSummary::new(&s.reconstructor).expect("layout");
    assert_eq!(configuration.mode, "ltao");
    assert_eq!(configuration.wfs.len(), 5);
    assert_eq!(configuration.slopes, 4 * 2 * 256 + 2 * 4);
    assert_eq!(configuration.commands, 17 * 17);
    assert_eq!(configuration.coefficients, 3 * 32 * 32);
    let f = configuration.footprint;
    assert_eq!(f.total_bytes, f.plan_bytes + f.state_bytes + f.scratch_bytes);
    let probes = vec![probe(0.0, 0.0, 0.6), probe(30.0, 0.0, 0.5), probe(60.0, 60.0, 0.2)];
    let field = FieldMeans::from_probes(&probes);
    assert_eq!(field.all.as_ref().unwrap().probes, 3);
    let central = field.central_arcmin.clone().unwrap();
    assert_eq!(central.probes, 2);
    assert!((central.strehl - 0.55).abs() < 1e-12);
    let times: Vec<f64> = (1..=100).map(|i| i as f64).collect();
    let t = TimeStats::from_samples(&times);
    assert_eq!((t.median, t.p99, t.max, t.count), (50.5, 99.0, 100.0, 100));
    let summary = Summary {
        scenario: "ltao-small".into(),
        configuration,
        alpha: 1.25e-3,
        steps: 300,
        steps_done: 300,
        complete: true,
        settle: 50,
        bad_frames: 0,
        not_measured: None,
        loop_rate_hz: 500.0,
        wavelength_um: 2.2,
        wavelengths_um: vec![2.2, 1.65],
        diffraction_limit: Vec::new(),
        probes,
        field,
        reconstruction_ms: t,
        simulation_ms: TimeStats::from_samples(&[]),
        telemetry: Some(output::summary::TelemetryRows { kept: 100, dropped: 20, every: 5 }),
        provenance: output::provenance::Provenance::now("ltao-small", &s, None),
        settling_time_s: Some(0.05),
        budget: None,
        stroke: Vec::new(),
        realised_atmosphere: None,
        seeds: None,
    };
    let json = output::to_json(&summary);
    assert!(json.contains("\"central_arcmin\""));
    let back: Summary = serde_json::from_str(&json).unwrap();
    assert_eq!(back, summary);
}

#[test]
fn telemetry_is_bounded_and_written_as_fits() {
    let layout = TelemetryLayout {
        subapertures: vec![2, 1],
        actuators: vec![3],
        probes_arcsec: vec![[0.0, 0.0], [30.0, -30.0]],
        loop_rate: 500.0,
        active: Vec::new(),
    };
    assert_eq!((layout.slopes(), layout.commands(), layout.probes()), (10, 9, 2));
    let keep = Keep { every: 2, last: 3 };
    let mut t = Telemetry::new(layout.clone(), keep);
    for step in 0..11 {
        let slopes: Vec<f32> = (0..10).map(|i| (step * 100 + i) as f32).collect();
        let commands = vec![step as f32; 9];
        let residuals = [step as f32, -(step as f32)];
        let evaluated = step % 4 == 0;
        let kept = t.record(step, &slopes, &commands, evaluated.then_some(&residuals[..]));
        assert_eq!(kept, step % 2 == 0);
    }
    assert_eq!(t.steps().collect::<Vec<_>>(), vec![6, 8, 10]);
    assert_eq!(t.dropped(), 3);
    assert_eq!(t.memory_bytes(), 3 * layout.row_bytes());
    assert_eq!(Keep::within(10 * layout.row_bytes() + 3, 5, &layout), Keep { every: 5, last: 10 });

    let dir = scratch("telemetry");
    let out = OutputDir::create(&dir).unwrap();
    let written = t.write_fits(&out).unwrap();
    assert_eq!(written.len(), 3);
    assert_eq!(entries(&dir), vec!["commands.fits", "residuals.fits", "slopes.fits"]);
    let slopes = fits::read(dir.join("slopes.fits")).unwrap();
    assert_eq!(slopes.shape, vec![3, 10]);
    assert_eq!(slopes.data[0], 600.0);
    assert_eq!(slopes.data[29], 1009.0);
    assert_eq!(slopes.keyword("EXTNAME"), Some("SLOPES"));
    assert_eq!(slopes.keyword("WFS2OFF"), Some("8"));
    assert_eq!(slopes.keyword("WFS2NS"), Some("1"));
    let commands = fits::read(dir.join("commands.fits")).unwrap();
    assert_eq!(commands.shape, vec![3, 9]);
    assert_eq!(commands.keyword("DM1NA"), Some("3"));
    let residuals = fits::read(dir.join("residuals.fits")).unwrap();
    assert_eq!(residuals.shape, vec![3, 2]);
    assert!(residuals.data[0].is_nan(), "step 6 was not evaluated");
    assert_eq!(&residuals.data[2..4], &[8.0, -8.0]);
    assert_eq!(residuals.keyword("PRB2Y"), Some("-30.0"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn truncated_scenario_files_are_errors_at_every_cut() {
    // A file cut anywhere before its last line (a partial copy, a full disk) is an error that
    // names the problem, never a panic and never a silently different scenario. (A cut inside
    // the last value can leave a shorter valid number; fewha's own writes are atomic, so a
    // partial file never appears under the final name.)
    let text = ltao_text();
    let last_line = text.trim_end().rfind('\n').unwrap_or(0);
    let mut cuts = 0;
    for cut in (0..last_line).step_by(23) {
        if !text.is_char_boundary(cut) {
            continue;
        }
        cuts += 1;
        let e = from_toml(&text[..cut]).expect_err("a truncated scenario must not parse");
        assert!(!e.to_string().is_empty());
    }
    assert!(cuts > 20, "{cuts}");
}

/// Every HDU carries `DATASUM` and `CHECKSUM`, and the FITS checksum convention holds: the
/// ones' complement sum of each whole HDU (header and data) is all ones, and `CHECKSUM` is
/// 16 characters of the convention's alphabet.
#[test]
fn every_hdu_sums_to_all_ones_under_its_checksum() {
    let a: Vec<f32> = (0..777).map(|i| (i as f32 * 0.37).sin() * 1e3).collect();
    let b: Vec<i32> = (0..35).map(|i| i * 7 - 100).collect();
    let images = [ImageHdu::f32("A", &[21, 37], &a), ImageHdu::i32("B", &[5, 7], &b)];
    let bytes = fits::to_bytes(&[Card::new("RUN", 3, "a card")], &images).unwrap();
    let sum = |hdu: &[u8]| {
        let mut s: u64 = 0;
        for w in hdu.chunks_exact(4) {
            s += u64::from(u32::from_be_bytes([w[0], w[1], w[2], w[3]]));
            s = (s & 0xffff_ffff) + (s >> 32);
        }
        s as u32
    };
    // The primary HDU is one header block; then per image one header block and its data.
    let blocks = |values: usize| (values * 4).div_ceil(BLOCK) * BLOCK;
    let hdus = [&bytes[..BLOCK], &bytes[BLOCK..2 * BLOCK + blocks(a.len())], &bytes[2 * BLOCK + blocks(a.len())..]];
    assert_eq!(bytes.len(), 3 * BLOCK + blocks(a.len()) + blocks(b.len()));
    for hdu in hdus {
        let header = String::from_utf8_lossy(&hdu[..BLOCK]).into_owned();
        let card = header.as_bytes().chunks(CARD).find(|c| c.starts_with(b"CHECKSUM=")).expect("CHECKSUM card");
        let value = &card[11..27];
        assert!(value.iter().all(|c| c.is_ascii_alphanumeric()), "{:?}", String::from_utf8_lossy(value));
        assert!(header.contains("DATASUM ="));
        assert_eq!(sum(hdu), 0xffff_ffff, "HDU checksum");
    }
}

// ---- scenario values: the key as written, the value in its unit, the range (issue 30) ----

/// The message of the scenario `text` (from `from_toml`), which must be a value error.
fn value_error(text: &str) -> String {
    match from_toml(text) {
        Err(e) => match e.problem() {
            Problem::Structure(m) => m.clone(),
            other => panic!("not a value error: {other}"),
        },
        Ok(_) => panic!("should be refused"),
    }
}

/// Class 10: a negative seed is refused with the key and the range, where it used to be read
/// as 2^64 - 1; the largest accepted one reads back exactly.
#[test]
fn negative_seeds_are_refused_with_the_range() {
    let text = ltao_text();
    assert_eq!(
        value_error(&text.replacen("seed = 1", "seed = -1", 1)),
        "simulation.seed: is -1; accepted: [0, 9223372036854775807]"
    );
    let top = from_toml(&text.replacen("seed = 1", "seed = 9223372036854775807", 1)).unwrap();
    assert_eq!(top.simulation.seed, i64::MAX as u64);
}

/// `from_toml` checks what `parse` only reads: a value out of its physical range.
#[test]
fn from_toml_checks_what_parse_reads() {
    let text = ltao_text().replacen("lgs_jitter_arcsec = 0.1", "lgs_jitter_arcsec = -1.0", 1);
    assert!(parse(&text).is_ok());
    assert_eq!(value_error(&text), "simulation.lgs_jitter_arcsec: is -1 arcsec; accepted: [0, 10] arcsec");
}

/// The structural messages name the key first, as the value messages do, counting the tables
/// from 1.
#[test]
fn structural_messages_name_the_key_first() {
    let m = value_error(&ltao_text().replacen("height = 90000.0\n", "", 1));
    assert_eq!(m, "wfs[1].height: missing; a laser guide star needs it (m)");
    let m = value_error(&ltao_text().replacen("alpha_scale = 1.0", "alpha_scale = 1.0\nalpha = 2.0", 1));
    assert_eq!(m, "solver: give exactly one of alpha_scale and alpha, not both");
}
