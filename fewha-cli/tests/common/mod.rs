//! Helpers shared by the host's integration tests (each test crate uses some of them).
#![allow(dead_code)]

use std::path::Path;
use std::process::{Child, Command, Stdio};

/// A version-1.0 `.npy` file of a 1-D array (`descr` "<f4" or "<f8" or "<i4") of `len`
/// values whose little-endian bytes are `data`.
pub fn npy(descr: &str, len: usize, data: &[u8]) -> Vec<u8> {
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({len},), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// A version-2.0 `.npy` preamble whose header length field says `claimed` bytes, followed by
/// `header` (which may be shorter or longer than claimed).
pub fn npy_v2(claimed: u32, header: &[u8]) -> Vec<u8> {
    let mut out = b"\x93NUMPY\x02\x00".to_vec();
    out.extend_from_slice(&claimed.to_le_bytes());
    out.extend_from_slice(header);
    out
}

/// A version-2.0 `.npy` file of the header dictionary `text` (and a newline), no data.
pub fn npy_dict(text: &str) -> Vec<u8> {
    npy_v2(text.len() as u32 + 1, format!("{text}\n").as_bytes())
}

/// A `.npy` header dictionary whose shape is `depth` nested tuples, as a version-2.0 file
/// with the true header length.
pub fn npy_nested(depth: usize) -> Vec<u8> {
    let header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {}{}, }}\n", "(".repeat(depth), ")".repeat(depth));
    npy_v2(header.len() as u32, header.as_bytes())
}

/// A FITS header: the cards (each padded to 80 characters), END, padded to a 2880-byte block.
pub fn fits_header(cards: &[&str]) -> Vec<u8> {
    let mut out = Vec::new();
    for c in cards.iter().chain(std::iter::once(&"END")) {
        let mut card = c.as_bytes().to_vec();
        card.resize(80, b' ');
        out.extend_from_slice(&card);
    }
    out.resize(out.len().div_ceil(2880) * 2880, b' ');
    out
}

/// An integer card `KEYWORD = value` in FITS fixed format.
pub fn fits_integer(keyword: &str, value: i128) -> String {
    format!("{keyword:<8}= {value:>20}")
}

/// An empty primary HDU (`NAXIS = 0`, `EXTEND = T`), for files whose image is an extension.
pub fn fits_empty_primary() -> Vec<u8> {
    fits_header(&[
        "SIMPLE  =                    T",
        "BITPIX  =                    8",
        "NAXIS   =                    0",
        "EXTEND  =                    T",
    ])
}

/// Makes a FIFO at `path` with the system's `mkfifo`.
pub fn mkfifo(path: &Path) {
    let status = Command::new("mkfifo").arg(path).status().expect("run mkfifo");
    assert!(status.success(), "mkfifo {}", path.display());
}

/// A shell command writing into a FIFO (`yes`, `cat /dev/urandom`, `cat FILE`): started
/// before the reader, as `sh -c 'exec COMMAND > FIFO'`, and killed and reaped when dropped,
/// whether or not the reader ever opened the FIFO (then the writer still waits in `open`).
pub struct Feeder(Child);

impl Feeder {
    /// Starts `command` (a shell command line) with its output into `fifo`.
    pub fn start(fifo: &Path, command: &str) -> Self {
        let child = Command::new("sh")
            .arg("-c")
            .arg(format!("exec {command} > \"$0\""))
            .arg(fifo)
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start the FIFO's writer");
        Self(child)
    }
}

impl Drop for Feeder {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
