//! Illumination of a sensor's fine cells and subapertures (docs/design.md §3.2), measured at setup by
//! supersampling the annular pupil.
//!
//! A fine cell is illuminated when at least `threshold` of its area (estimated on a
//! `SUPERSAMPLING x SUPERSAMPLING` grid of sample points at sub-cell centres) lies inside the
//! annulus of outer diameter D and inner diameter `obstruction * D`. A subaperture is active
//! when its illuminated cells cover at least `threshold` of its area, and its slope scale is
//! `k / (illuminated cells)` (0 when inactive). Geometry is done in f64, which is IEEE on
//! every target, so every target builds the same masks.

use crate::config::{Telescope, Wfs};
use crate::error::Error;

/// Sample points per fine-cell side when measuring illumination.
pub const SUPERSAMPLING: usize = 16;

/// Fills the fine-cell mask ((k n_s)^2), the active mask (n_s^2) and the slope scales
/// (n_s^2); returns the number of active subapertures. With `given` (the caller's n_s^2
/// active mask, validated) the active subapertures are those, and a given one whose cells
/// the pupil leaves all unlit has all its cells lit (a host's valid subaperture is modelled
/// as fully illuminated rather than dropped).
pub fn illuminate(
    telescope: &Telescope,
    wfs: &Wfs,
    given: Option<&[u8]>,
    illuminated: &mut [u8],
    active: &mut [u8],
    scale: &mut [f32],
) -> u32 {
    illuminate_cells(telescope, wfs, illuminated);
    if let Some(given) = given {
        light_given(wfs, given, illuminated);
    }
    activate(wfs, given, illuminated, active, scale)
}

/// Lights every cell of a given active subaperture that has none lit.
fn light_given(wfs: &Wfs, given: &[u8], illuminated: &mut [u8]) {
    let ns = wfs.subapertures as usize;
    let k = wfs.nodes_per_subaperture as usize;
    for (s, _) in given.iter().enumerate().filter(|(_, v)| **v != 0) {
        let cells = || subaperture_cells(ns, k, s);
        if !cells().any(|c| illuminated.get(c).is_some_and(|v| *v != 0)) {
            for c in cells() {
                if let Some(v) = illuminated.get_mut(c) {
                    *v = 1;
                }
            }
        }
    }
}

/// The fine-cell indices of subaperture `s` (row-major over the `n_s x n_s` subapertures) in
/// the `(k n_s)^2` cell mask, row by row.
fn subaperture_cells(ns: usize, k: usize, s: usize) -> impl Iterator<Item = usize> {
    let (si, sj, nf) = (s / ns, s % ns, ns * k);
    (0..k * k).map(move |c| (si * k + c / k) * nf + sj * k + c % k)
}

/// Fills the fine-cell mask ((k n_s)^2 elements): 1 where at least the threshold of the cell
/// lies inside the annulus.
fn illuminate_cells(telescope: &Telescope, wfs: &Wfs, illuminated: &mut [u8]) {
    let ns = wfs.subapertures as usize;
    let k = wfs.nodes_per_subaperture as usize;
    let nf = ns * k;
    let diameter = telescope.diameter as f64;
    let outer2 = (diameter / 2.0) * (diameter / 2.0);
    let inner = telescope.obstruction as f64 * diameter / 2.0;
    let inner2 = inner * inner;
    let cell = diameter / nf as f64;
    let threshold = wfs.illumination_threshold as f64;
    let samples = (SUPERSAMPLING * SUPERSAMPLING) as f64;

    for i in 0..nf {
        for j in 0..nf {
            let y0 = -diameter / 2.0 + i as f64 * cell;
            let x0 = -diameter / 2.0 + j as f64 * cell;
            let mut inside = 0usize;
            for a in 0..SUPERSAMPLING {
                let y = y0 + (a as f64 + 0.5) * cell / SUPERSAMPLING as f64;
                for b in 0..SUPERSAMPLING {
                    let x = x0 + (b as f64 + 0.5) * cell / SUPERSAMPLING as f64;
                    let r2 = x * x + y * y;
                    if r2 <= outer2 && r2 >= inner2 {
                        inside += 1;
                    }
                }
            }
            if let Some(cell) = illuminated.get_mut(i * nf + j) {
                *cell = u8::from(inside as f64 >= threshold * samples);
            }
        }
    }
}

/// Fills the active mask (n_s^2) and, where `scale` has room, the slope scales from the
/// fine-cell mask; returns the number of active subapertures. A subaperture is active when
/// its lit cells cover the threshold of it, or, with `given`, when the given mask says so
/// (and a cell is lit, which [`light_given`] ensured).
fn activate(wfs: &Wfs, given: Option<&[u8]>, illuminated: &[u8], active: &mut [u8], scale: &mut [f32]) -> u32 {
    let ns = wfs.subapertures as usize;
    let k = wfs.nodes_per_subaperture as usize;
    let threshold = wfs.illumination_threshold as f64;
    let mut count = 0u32;
    for s in 0..ns * ns {
        let cells: usize = subaperture_cells(ns, k, s).map(|c| illuminated.get(c).copied().unwrap_or(0) as usize).sum();
        let wanted = match given {
            None => cells as f64 >= threshold * (k * k) as f64,
            Some(given) => given.get(s).is_some_and(|v| *v != 0),
        };
        let is_active = cells > 0 && wanted;
        if let Some(a) = active.get_mut(s) {
            *a = u8::from(is_active);
        }
        if let Some(v) = scale.get_mut(s) {
            *v = if is_active { (k as f64 / cells as f64) as f32 } else { 0.0 };
        }
        count += u32::from(is_active);
    }
    count
}

impl Wfs {
    /// Elements of the scratch of [`Wfs::active_subapertures`]: one per fine cell,
    /// `(k n_s)^2`.
    pub const fn illumination_scratch_len(&self) -> usize {
        self.fine_cells() * self.fine_cells()
    }

    /// The active-subaperture mask of this sensor behind `telescope`'s annular pupil, the one
    /// a plan builds (1: the subaperture's slopes are used, 0: ignored), row-major over the
    /// `n_s x n_s` subapertures, without building a plan; returns the number of active
    /// subapertures. `active` has `n_s^2` elements and `scratch` (its contents on entry do not
    /// matter, left unspecified on return) at least [`Wfs::illumination_scratch_len`].
    ///
    /// # Errors
    ///
    /// [`Error::BufferLength`] for an `active` of another length or a shorter `scratch`.
    pub fn active_subapertures(
        &self,
        telescope: &Telescope,
        active: &mut [u8],
        scratch: &mut [u8],
    ) -> Result<u32, Error> {
        let subapertures = self.subapertures as usize * self.subapertures as usize;
        Error::check_len("active", subapertures, active.len())?;
        let cells = self.illumination_scratch_len();
        let Some(scratch) = scratch.get_mut(..cells) else {
            return Err(Error::BufferLength { buffer: "scratch", expected: cells, found: scratch.len() });
        };
        illuminate_cells(telescope, self, scratch);
        Ok(activate(self, None, scratch, active, &mut []))
    }
}
