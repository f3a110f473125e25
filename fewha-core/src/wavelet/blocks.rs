//! The Mallat blocks of a layer's coefficients (the approximation, then per scale `j` the
//! Horizontal, Vertical and Diagonal details, [`super::classify`]) and the row bands they
//! form. The prior D and the preconditioner J are constant on every block (docs/design.md
//! §3.5, §3.6). Every row of one band crosses the same blocks at the same columns, so the
//! plan keeps, per layer, one row of values per band: `(J + 1) n` values instead of `n^2`.

use super::{classify, max_levels, Orientation};

/// Blocks of a layer of `levels` levels: the approximation and three per scale.
pub const fn block_count(levels: u32) -> usize {
    1 + 3 * levels as usize
}

/// The block of the coefficient at Mallat index `(row, col)`: 0 for the approximation,
/// `1 + 3 j + o` for the details of scale `j` and orientation `o` (0 Horizontal, 1 Vertical,
/// 2 Diagonal).
pub const fn block_of(n: usize, levels: u32, row: usize, col: usize) -> usize {
    match classify(n, levels, row, col) {
        (_, Orientation::Approximation) => 0,
        (j, Orientation::Horizontal) => 1 + 3 * j as usize,
        (j, Orientation::Vertical) => 2 + 3 * j as usize,
        (j, Orientation::Diagonal) => 3 + 3 * j as usize,
    }
}

/// Row bands of a layer of `levels` levels: the approximation's rows, then one per scale.
pub const fn band_count(levels: u32) -> usize {
    1 + levels as usize
}

/// The band of row `row` of an `n x n` layer (`n` a power of two): 0 for the rows of the
/// approximation's height (`row < a`, `a = n >> levels`), `1 + j` for the rows
/// `a 2^j <= row < a 2^(j+1)` of scale `j`. Such a row crosses the approximation (or
/// Horizontal `j`, then Diagonal `j`) and then Vertical `j'` of every finer scale `j'`: the
/// same blocks at the same columns for every row of the band.
pub const fn row_band(n: usize, levels: u32, row: usize) -> usize {
    let levels = if levels > max_levels(n) { max_levels(n) } else { levels };
    let a = n >> levels;
    if a == 0 || row < a {
        0
    } else {
        let band = 1 + (usize::BITS - 1 - (row / a).leading_zeros()) as usize;
        if band > levels as usize {
            levels as usize
        } else {
            band
        }
    }
}

/// The first row of band `band` (the row whose blocks stand for the band's).
pub const fn band_row(n: usize, levels: u32, band: usize) -> usize {
    let levels = if levels > max_levels(n) { max_levels(n) } else { levels };
    match band {
        0 => 0,
        _ => (n >> levels) << (band - 1),
    }
}
