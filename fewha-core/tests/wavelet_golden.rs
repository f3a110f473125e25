//! Golden tests of the wavelet transform against PyWavelets
//! (`tests/data/wavelet/make_golden.py`: `coeffs_to_array(wavedec2(x, w, 'periodization', J))`).
#![allow(clippy::panic)] // a test reports a failure by panicking

use fewha_core::internals::wavelet::{classify, forward_2d, inverse_2d, scratch_len, Orientation, Wavelet};
use std::path::{Path, PathBuf};

/// Relative tolerance: max |err| <= TOL * max |expected|.
const TOL: f64 = 2e-5;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/wavelet")
}

fn read(name: &str) -> String {
    let path = data_dir().join(name);
    match std::fs::read_to_string(&path) {
        Ok(s) => s,
        Err(e) => panic!("cannot read {}: {e}", path.display()),
    }
}

fn wavelet(name: &str) -> Wavelet {
    match Wavelet::from_name(name) {
        Some(w) => w,
        None => panic!("unknown wavelet {name}"),
    }
}

/// Header line split into words, and the values of the remaining lines.
fn parse_values<T: std::str::FromStr>(text: &str) -> (Vec<String>, Vec<T>)
where
    T::Err: std::fmt::Display,
{
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().split_whitespace().map(str::to_owned).collect();
    let values = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| match l.trim().parse::<T>() {
            Ok(v) => v,
            Err(e) => panic!("bad value {l:?}: {e}"),
        })
        .collect();
    (header, values)
}

/// Value of `key` in a header `word key value key value ...`.
fn field<'a>(header: &'a [String], key: &str) -> &'a str {
    match header.iter().position(|w| w == key) {
        Some(i) if i + 1 < header.len() => &header[i + 1],
        _ => panic!("header {header:?} lacks {key}"),
    }
}

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

#[test]
fn filters_match_pywavelets() {
    let text = read("filters.txt");
    let mut seen = 0;
    for line in text.lines().skip(1) {
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.len() < 3 {
            continue;
        }
        let w = wavelet(words[0]);
        let table = match words[1] {
            "lo" => w.dec_lo(),
            "hi" => w.dec_hi(),
            other => panic!("bad filter kind {other}"),
        };
        let expected: Vec<f64> = words[2..].iter().map(|s| s.parse::<f64>().unwrap_or(f64::NAN)).collect();
        assert_eq!(table.len(), expected.len(), "{line}");
        assert_eq!(w.taps(), expected.len(), "{line}");
        for (k, (&got, &want)) in table.iter().zip(&expected).enumerate() {
            // Exactly the PyWavelets float64 value rounded to nearest f32.
            assert_eq!(got.to_bits(), (want as f32).to_bits(), "{line} tap {k}");
        }
        seen += 1;
    }
    assert_eq!(seen, 2 * Wavelet::ALL.len(), "a lo and a hi line per wavelet");
}

#[test]
fn forward_and_inverse_match_pywavelets() {
    let mut files: Vec<String> = std::fs::read_dir(data_dir())
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|name| name.starts_with("fwd_") && name.ends_with(".txt"))
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    assert!(files.len() >= 44, "only {} golden cases found", files.len());

    let mut worst_fwd = (0.0f64, String::new());
    let mut worst_inv = (0.0f64, String::new());
    let mut covered = [[false; 8]; Wavelet::ALL.len()]; // [wavelet][log2 n + 1]
    for name in &files {
        let (header, expected) = parse_values::<f64>(&read(name));
        let w = wavelet(field(&header, "wavelet"));
        let n: usize = field(&header, "n").parse().unwrap_or(0);
        let levels: u32 = field(&header, "levels").parse().unwrap_or(99);
        // The inputs are f32 values (make_golden.py rounds its draws to float32 and feeds
        // PyWavelets their exact float64 widening), written as shortest f32 decimals.
        let (_, input32) = parse_values::<f32>(&read(&format!("input_n{n}.txt")));
        let input: Vec<f64> = input32.iter().map(|&v| f64::from(v)).collect();
        assert_eq!(expected.len(), n * n, "{name}");
        assert_eq!(input.len(), n * n, "{name}");
        covered[w as usize][n.trailing_zeros() as usize] = true;

        let mut scratch = vec![0.0f32; scratch_len(n)];

        // Forward.
        let mut data = input32.clone();
        forward_2d(w, levels, n, &mut data, &mut scratch);
        let scale = max_abs(expected.iter().copied());
        let err = max_abs(data.iter().zip(&expected).map(|(&g, &e)| f64::from(g) - e));
        let rel = err / scale;
        assert!(rel <= TOL, "{name}: forward max rel err {rel:e} (max abs err {err:e}, scale {scale:e})");
        if rel >= worst_fwd.0 {
            worst_fwd = (rel, name.clone());
        }

        // Inverse of the expected coefficients recovers the input.
        let mut data: Vec<f32> = expected.iter().map(|&v| v as f32).collect();
        inverse_2d(w, levels, n, &mut data, &mut scratch);
        let scale = max_abs(input.iter().copied());
        let err = max_abs(data.iter().zip(&input).map(|(&g, &e)| f64::from(g) - e));
        let rel = err / scale;
        assert!(rel <= TOL, "{name}: inverse max rel err {rel:e}");
        if rel >= worst_inv.0 {
            worst_inv = (rel, name.clone());
        }
    }
    // Every wavelet is checked at n = 2 .. 32.
    for (wi, row) in covered.iter().enumerate() {
        assert!(row[1..=5].iter().all(|&c| c), "wavelet {wi}: {row:?}");
    }
    println!(
        "golden: {} cases; forward max rel err {:.3e} ({}); inverse max rel err {:.3e} ({})",
        files.len(),
        worst_fwd.0,
        worst_fwd.1,
        worst_inv.0,
        worst_inv.1
    );
}

#[test]
fn classify_matches_pywavelets_layout() {
    let mut seen = 0;
    for (n, levels) in [(8usize, 2u32), (16, 4), (32, 3)] {
        let name = format!("layout_n{n}_L{levels}.txt");
        let text = read(&name);
        let labels: Vec<&str> = text.lines().skip(1).filter(|l| !l.is_empty()).collect();
        assert_eq!(labels.len(), n * n, "{name}");
        for (idx, label) in labels.iter().enumerate() {
            let (row, col) = (idx / n, idx % n);
            let (j, o) = classify(n, levels, row, col);
            let o = match o {
                Orientation::Approximation => "A",
                Orientation::Horizontal => "H",
                Orientation::Vertical => "V",
                Orientation::Diagonal => "D",
            };
            assert_eq!(format!("{j} {o}"), *label, "{name} at ({row}, {col})");
        }
        seen += 1;
    }
    assert_eq!(seen, 3);
}
