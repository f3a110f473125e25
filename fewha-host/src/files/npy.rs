//! A reader of NumPy `.npy` files (format versions 1.0, 2.0 and 3.0) holding f32 or f64
//! arrays of any shape, little- or big-endian, C or Fortran order.
//!
//! Written by hand: the format is a magic string, a version, a header length and a Python
//! dictionary literal (`{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }`) before
//! the raw data, and the `.npy` crate would bring a general Python-literal parser (with a
//! proc-macro grammar generator) for that one dictionary. The small parser here reads
//! exactly the literals NumPy writes: strings, `True`/`False`, integers and tuples.
//!
//! The values come back as f64 in row-major (C) order whatever the file's order, with the
//! shape slowest axis first as NumPy reports it; an empty shape `()` is a scalar (one value).
//!
//! Bounds, so that a crafted header cannot exhaust the reader: the header is at most
//! [`MAX_HEADER`] bytes, tuples nest at most [`MAX_NESTING`] deep (the parser is recursive),
//! a shape has at most [`MAX_RANK`] axes, and the data size the shape gives is computed with
//! checked arithmetic and compared with the bytes really there before anything is allocated.

use std::path::Path;

use super::{FileError, Problem};

/// The magic string every `.npy` file starts with.
pub const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// The longest header read. NumPy itself refuses headers over 10 000 bytes unless told
/// otherwise; a float array's header is under 2 KiB even with [`MAX_RANK`] axes.
pub const MAX_HEADER: usize = 64 << 10;

/// The deepest nesting of tuples read (NumPy writes one level, the shape).
pub const MAX_NESTING: usize = 16;

/// The most axes a shape may have: NumPy's own limit (`NPY_MAXDIMS`).
pub const MAX_RANK: usize = 64;

/// An array read from a `.npy` file.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    /// The values, row-major (C order).
    pub data: Vec<f64>,
    /// The shape, slowest axis first (`()` is a scalar).
    pub shape: Vec<usize>,
    /// The file's dtype, e.g. `<f4`.
    pub descr: String,
}

/// Reads the `.npy` file at `path`.
pub fn read_file(path: impl AsRef<Path>) -> Result<NpyArray, FileError> {
    let path = path.as_ref();
    let bytes = super::read_bounded_checked(path, super::ARRAY_FILE, MAGIC.len(), check_start)?;
    read(&bytes).map_err(|e| e.with_path(path))
}

/// Refuses the first bytes of a file (at least the magic's 6 when the file has them) that
/// cannot start a `.npy` file, with the error [`read`] gives; a shorter start passes (the
/// whole file is then too short, and [`read`] says so).
pub fn check_start(start: &[u8]) -> Result<(), FileError> {
    let n = start.len().min(MAGIC.len());
    if start[..n] != MAGIC[..n] {
        return Err(not_npy());
    }
    Ok(())
}

fn not_npy() -> FileError {
    format("not a .npy file: it does not start with \\x93NUMPY".into())
}

fn format(message: String) -> FileError {
    FileError::new(Problem::Format(message))
}

fn truncated(what: &str, needed: usize, available: usize) -> FileError {
    FileError::new(Problem::Truncated { what: what.to_string(), needed: needed as u64, available: available as u64 })
}

/// Reads an f32 or f64 array from the bytes of a `.npy` file.
pub fn read(bytes: &[u8]) -> Result<NpyArray, FileError> {
    check_start(bytes)?;
    if bytes.len() < 8 {
        return Err(truncated("the .npy preamble", 8, bytes.len()));
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (header_len, header_start) = match major {
        1 => {
            if bytes.len() < 10 {
                return Err(truncated("the .npy header length", 10, bytes.len()));
            }
            (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
        }
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(truncated("the .npy header length", 12, bytes.len()));
            }
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        _ => {
            return Err(FileError::new(Problem::Unsupported(format!(
                ".npy format version {major}.{minor} is not read (only 1.x, 2.x and 3.x)"
            ))))
        }
    };
    if header_len > MAX_HEADER {
        return Err(format(format!(
            "a .npy header of {header_len} bytes, more than {MAX_HEADER} (a float array's header is under 2 KiB): not a .npy file fewha reads"
        )));
    }
    let available = bytes.len() - header_start;
    if available < header_len {
        return Err(truncated("the .npy header", header_len, available));
    }
    let data_start = header_start + header_len;
    let header = std::str::from_utf8(&bytes[header_start..data_start])
        .map_err(|_| format("the .npy header is not text".into()))?;
    let header = parse_header(header)?;
    let (big_endian, width) = match header.descr.as_str() {
        "<f4" => (false, 4),
        ">f4" => (true, 4),
        "=f4" => (cfg!(target_endian = "big"), 4),
        "<f8" => (false, 8),
        ">f8" => (true, 8),
        "=f8" => (cfg!(target_endian = "big"), 8),
        other => {
            return Err(FileError::new(Problem::Unsupported(format!(
                "dtype {} ({}) is not read: only float32 and float64 ('<f4', '>f4', '<f8', '>f8')",
                quoted_start(other),
                describe(other)
            ))))
        }
    };
    let count = header
        .shape
        .iter()
        .try_fold(1usize, |a, &n| a.checked_mul(n))
        .ok_or_else(|| format(format!("shape {:?} is too large", header.shape)))?;
    let needed = count.checked_mul(width).ok_or_else(|| format(format!("shape {:?} is too large", header.shape)))?;
    let available = bytes.len() - data_start;
    if available < needed {
        return Err(truncated(&format!("the data ({count} values of {})", header.descr), needed, available));
    }
    if available > needed {
        return Err(format(format!(
            "{} bytes after the data of shape {:?} ({}): not a single array",
            available - needed,
            header.shape,
            header.descr
        )));
    }
    // `raw` holds exactly `needed` bytes: the values are sized by the file, not the header.
    let raw = &bytes[data_start..];
    let mut data: Vec<f64> = match (width, big_endian) {
        (4, false) => raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
        (4, true) => raw.chunks_exact(4).map(|c| f32::from_be_bytes(c.try_into().unwrap()) as f64).collect(),
        (_, false) => raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect(),
        (_, true) => raw.chunks_exact(8).map(|c| f64::from_be_bytes(c.try_into().unwrap())).collect(),
    };
    if header.fortran_order && header.shape.len() > 1 {
        data = fortran_to_c(&data, &header.shape);
    }
    Ok(NpyArray { data, shape: header.shape, descr: header.descr })
}

/// A few words on a dtype code, for error messages.
fn describe(descr: &str) -> &'static str {
    match descr.trim_start_matches(['<', '>', '=', '|']).chars().next() {
        Some('i') => "signed integers",
        Some('u') => "unsigned integers",
        Some('b') => "booleans",
        Some('f') => "floats of another width",
        Some('c') => "complex numbers",
        Some('U' | 'S') => "strings",
        Some('O') => "Python objects",
        _ => "an unknown type",
    }
}

/// Reorders column-major values of `shape` to row-major. The product of `shape` is
/// `data.len()` (checked by [`read`]), so no stride below overflows.
fn fortran_to_c(data: &[f64], shape: &[usize]) -> Vec<f64> {
    if data.is_empty() {
        return Vec::new();
    }
    let rank = shape.len();
    // Strides of the Fortran layout: the first axis is fastest.
    let mut strides = vec![1usize; rank];
    for axis in 1..rank {
        strides[axis] = strides[axis - 1] * shape[axis - 1];
    }
    let mut out = Vec::with_capacity(data.len());
    let mut index = vec![0usize; rank];
    for _ in 0..data.len() {
        out.push(data[index.iter().zip(&strides).map(|(i, s)| i * s).sum::<usize>()]);
        // Advance the C-order multi-index (last axis fastest).
        for axis in (0..rank).rev() {
            index[axis] += 1;
            if index[axis] < shape[axis] {
                break;
            }
            index[axis] = 0;
        }
    }
    out
}

struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
}

#[derive(Debug)]
enum Literal {
    Text(String),
    Bool(bool),
    Int(u64),
    Tuple(Vec<Literal>),
    List,
}

fn parse_header(text: &str) -> Result<Header, FileError> {
    let bad = |m: &str| format(format!("bad .npy header {}: {m}", quoted_start(text.trim_end())));
    let mut p = Parser { s: text.as_bytes(), at: 0, depth: 0 };
    p.space();
    if !p.eat(b'{') {
        return Err(bad("expected a dictionary"));
    }
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        p.space();
        if p.eat(b'}') {
            break;
        }
        let key = match p.literal().map_err(|m| bad(&m))? {
            Literal::Text(k) => k,
            _ => return Err(bad("dictionary keys must be strings")),
        };
        p.space();
        if !p.eat(b':') {
            return Err(bad("expected ':'"));
        }
        p.space();
        let value = p.literal().map_err(|m| bad(&m))?;
        match (key.as_str(), value) {
            ("descr", Literal::Text(d)) => descr = Some(d),
            ("descr", Literal::List) => {
                return Err(FileError::new(Problem::Unsupported(
                    "structured dtypes (records) are not read: only float32 and float64 arrays".into(),
                )))
            }
            ("fortran_order", Literal::Bool(b)) => fortran = Some(b),
            ("shape", Literal::Tuple(items)) if items.len() > MAX_RANK => {
                return Err(bad(&format!("a shape of {} axes, more than NumPy's {MAX_RANK}", items.len())))
            }
            ("shape", Literal::Tuple(items)) => {
                let mut dims = Vec::with_capacity(items.len());
                for item in items {
                    match item {
                        Literal::Int(n) => dims.push(usize::try_from(n).map_err(|_| bad("dimension too large"))?),
                        _ => return Err(bad("shape entries must be integers")),
                    }
                }
                shape = Some(dims);
            }
            (k @ ("descr" | "fortran_order" | "shape"), v) => {
                return Err(bad(&format!("unexpected {k}: {}", quoted_start(&format!("{v:?}")))))
            }
            _ => {}
        }
        p.space();
        if !p.eat(b',') {
            p.space();
            if p.eat(b'}') {
                break;
            }
            return Err(bad("expected ',' or '}'"));
        }
    }
    Ok(Header {
        descr: descr.ok_or_else(|| bad("no 'descr'"))?,
        fortran_order: fortran.ok_or_else(|| bad("no 'fortran_order'"))?,
        shape: shape.ok_or_else(|| bad("no 'shape'"))?,
    })
}

/// `text` quoted for a message, cut after 200 characters (a header may be 64 KiB).
fn quoted_start(text: &str) -> String {
    const SHOWN: usize = 200;
    match text.char_indices().nth(SHOWN) {
        Some((cut, _)) => format!("{:?}... ({} bytes)", &text[..cut], text.len()),
        None => format!("{text:?}"),
    }
}

struct Parser<'a> {
    s: &'a [u8],
    at: usize,
    /// How many tuples the literal being read is inside.
    depth: usize,
}

impl Parser<'_> {
    fn space(&mut self) {
        while self.at < self.s.len() && self.s[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        if self.s.get(self.at) == Some(&c) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    /// The items of a tuple whose `(` was read, through its `)`.
    fn tuple_items(&mut self) -> Result<Vec<Literal>, String> {
        let mut items = Vec::new();
        loop {
            self.space();
            if self.eat(b')') {
                return Ok(items);
            }
            items.push(self.literal()?);
            self.space();
            if !self.eat(b',') {
                self.space();
                if self.eat(b')') {
                    return Ok(items);
                }
                return Err("expected ',' or ')' in a tuple".into());
            }
        }
    }

    fn literal(&mut self) -> Result<Literal, String> {
        match self.s.get(self.at) {
            Some(&q @ (b'\'' | b'"')) => {
                self.at += 1;
                let start = self.at;
                while self.at < self.s.len() && self.s[self.at] != q {
                    if self.s[self.at] == b'\\' {
                        self.at += 1;
                    }
                    self.at += 1;
                }
                if self.at >= self.s.len() {
                    return Err("unterminated string".into());
                }
                let text = String::from_utf8_lossy(&self.s[start..self.at]).into_owned();
                self.at += 1;
                Ok(Literal::Text(text))
            }
            Some(b'(') => {
                if self.depth == MAX_NESTING {
                    return Err(format!("tuples nested more than {MAX_NESTING} deep at byte {}", self.at));
                }
                self.at += 1;
                self.depth += 1;
                let tuple = self.tuple_items();
                self.depth -= 1;
                tuple.map(Literal::Tuple)
            }
            Some(b'[') => Ok(Literal::List),
            Some(c) if c.is_ascii_digit() => {
                let start = self.at;
                while self.at < self.s.len() && self.s[self.at].is_ascii_digit() {
                    self.at += 1;
                }
                // Python 2 wrote long integers with an L suffix.
                let digits = std::str::from_utf8(&self.s[start..self.at]).expect("digits");
                if self.s.get(self.at) == Some(&b'L') {
                    self.at += 1;
                }
                digits.parse().map(Literal::Int).map_err(|_| "integer too large".into())
            }
            _ => {
                let rest = &self.s[self.at..];
                if rest.starts_with(b"True") {
                    self.at += 4;
                    Ok(Literal::Bool(true))
                } else if rest.starts_with(b"False") {
                    self.at += 5;
                    Ok(Literal::Bool(false))
                } else {
                    Err(format!("unexpected text at byte {}", self.at))
                }
            }
        }
    }
}
