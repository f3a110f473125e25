//! The wavelet transform `W` (docs/design.md §3.4): a 2-D separable orthonormal discrete wavelet
//! transform with periodic boundaries ("periodization") on an `n x n` grid, `n = 2^m`,
//! Daubechies filters ([`Wavelet::ALL`]: db1..db4), `J` levels (`0 <= J <= m`). It reproduces
//! PyWavelets `coeffs_to_array(wavedec2(x, 'dbK', mode='periodization', level=J))`
//! coefficient for coefficient (checked by `tests/wavelet_golden.rs` against files made by
//! PyWavelets).
//!
//! # 1-D analysis step (the definition of every sum)
//!
//! For a signal `x` of even length `N`, a filter pair `lo`, `hi` of length `F`
//! ([`Wavelet::dec_lo`], [`Wavelet::dec_hi`]) and `h = F / 2`, the step produces `N / 2`
//! approximation and `N / 2` detail coefficients
//!
//! ```text
//! a[o] = sum_{k=0}^{F-1} lo[k] * x[(2 o + h - k) mod N]      o = 0 .. N/2
//! d[o] = sum_{k=0}^{F-1} hi[k] * x[(2 o + h - k) mod N]
//! ```
//!
//! evaluated as `acc = 0.0; for k in 0..F { acc = acc + lo[k] * x[..] }` (each product rounded
//! to f32, then each addition; never a fused multiply-add), one accumulator for `a` and one for
//! `d`. This is exactly PyWavelets' periodization convolution, also when `N < F` (db4 on a 2-
//! or 4-point sub-band at full depth): PyWavelets warns "level too high" but computes the same
//! periodic convolution, the index wrapping around the signal more than once.
//!
//! # 1-D synthesis step (the exact transpose)
//!
//! The transpose is written as a gather, one accumulator per output sample `t = 0 .. N`:
//!
//! ```text
//! acc = 0.0
//! for k in 0..F:                       (ascending)
//!     m = (t + k - h) mod N            (in 0 .. N)
//!     if m is even:
//!         o = m / 2
//!         acc = acc + lo[k] * a[o]
//!         acc = acc + hi[k] * d[o]
//! x[t] = acc
//! ```
//!
//! (`(2 o + h - k) mod N = t` holds exactly when `2 o = (t + k - h) mod N`, and for each `k`
//! at most one `o` in `0 .. N/2` satisfies it.) Because the filters are orthonormal this is
//! also the inverse, up to f32 rounding.
//!
//! # 2-D transform and layout
//!
//! The grid is row-major (`data[row * n + col]`, row <-> y, col <-> x, docs/design.md §2). Level
//! `l = 0 .. J` works on the top-left `s x s` block, `s = n >> l`, of the `n x n` array (row
//! stride `n`), in two separable passes, in this order (PyWavelets' `dwtn` order: axis 0 then
//! axis 1):
//!
//! 1. **column pass** (along y, axis 0): every column of the block is analysed; low-pass
//!    outputs go to rows `0 .. s/2`, high-pass outputs to rows `s/2 .. s`. It is computed a
//!    whole row at a time (`out_row[c] += lo[k] * in_row[c]` over contiguous `c`), the
//!    per-element sum order being the 1-D one. It reads `data`, writes `scratch` (stride `s`).
//! 2. **row pass** (along x, axis 1): every row is analysed; low-pass outputs to columns
//!    `0 .. s/2`, high-pass outputs to columns `s/2 .. s`. It reads `scratch`, writes `data`.
//!
//! After level `l` the block holds, with `b = s / 2`:
//!
//! ```text
//!            cols 0..b                 cols b..s
//! rows 0..b  approximation (-> l+1)    Vertical   (cV, PyWavelets 'ad': high along x)
//! rows b..s  Horizontal (cH, 'da':     Diagonal   (cD, 'dd')
//!            high along y)
//! ```
//!
//! so that after `J` levels the array is the Mallat layout of `pywt.coeffs_to_array`: the
//! `n/2^J` square approximation top-left, then per level from coarse to fine the three
//! detail blocks of size `n/2^J, 2n/2^J, .., n/2` ([`classify`] maps an index to its scale and
//! orientation). The inverse [`inverse_2d`] applies the transposed passes in reverse order:
//! levels from the coarsest (`s = n >> (J-1)`) to the finest (`s = n`), each the transposed
//! row pass (`data` -> `scratch`) then the transposed column pass (`scratch` -> `data`), each
//! output sample by the 1-D synthesis gather above (the column pass again a row at a time).
//!
//! # Implementation (same arithmetic, faster loops)
//!
//! All four passes keep the sums above element by element (same terms, same order, so the
//! same bits; `tests/wavelet_props.rs` checks this against a naive transcription of these docs)
//! but are arranged as loops over contiguous memory that a compiler (or a GPU kernel) can
//! vectorise: the column passes accumulate whole rows (`out_row[c] += lo[k] * in_row[c]`, `k`
//! the outer loop); the row passes work on the two polyphase components of a row
//! (`x[2u]`, `x[2u+1]`, copied into periodically padded buffers so that no index wraps
//! inside a loop): the analysis tap `k` reads component `(h - k) mod 2` at offset
//! `floor((h - k) / 2)`, and the synthesis output `x[2u + p]` takes exactly the taps
//! `k = (h + p) mod 2, +2, ..` (the ones with `m` even) from `a`, `d` at offset
//! `(p + k - h) / 2`.
//!
//! # Buffers
//!
//! Both directions work in place on `data` (`n * n` values) with a caller-supplied scratch of
//! [`scratch_len`]`(n) = n * n + 2 n + 8` values: the `s x s` output of the first pass of a
//! level, then the row passes' padded polyphase buffers. Scratch is written before it is read,
//! so its contents on entry (even NaN) never affect the result. No allocation, no panic: when a
//! precondition does not hold (`n` a power of two, `levels <= log2 n`, `data.len() == n * n`,
//! `scratch.len() >= scratch_len(n)`, all validated by the caller's plan) the kernels return
//! without touching `data`.
//!
//! The `*_split` variants take the two parts of that scratch as separate buffers, a level
//! block of at least `n * n` values and [`row_scratch_len`]`(n) = 2 n + 8` values of rows, so
//! that a caller can lend the block from a buffer that is idle at the time: the solver runs
//! `W^T` (phase 1) with the layer's adjoint accumulator as its block, and `W` (phase 3) with
//! the layer's grid, which phase 2 has finished reading (docs/design.md §3.7). The same bits.

mod blocks;
mod dwt;
mod filters;

pub use blocks::{band_count, band_row, block_count, block_of, row_band};
pub use dwt::inverse_levels_split;
pub use dwt::{forward_2d, forward_finest_columns, forward_finest_rows, forward_levels_split};
pub use dwt::{inverse_2d, inverse_2d_into, inverse_2d_into_split, inverse_finest_columns, inverse_finest_rows};

/// One wavelet's analysis filters (in `wavelet/filters.rs`): PyWavelets' `Wavelet(..).dec_lo`
/// and `.dec_hi`, rounded to f32, of the same even length (the taps F; checked at compile time
/// for every wavelet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaveletTable {
    /// Low-pass analysis filter.
    pub dec_lo: &'static [f32],
    /// High-pass analysis filter.
    pub dec_hi: &'static [f32],
}

/// Declares the wavelet family from one list, one line per wavelet (variant, scenario-file
/// name, table): the [`Wavelet`] enum, [`Wavelet::ALL`], [`Wavelet::NAMES`] and the
/// exhaustive [`Wavelet::table`] and [`Wavelet::name`].
macro_rules! wavelets {
    ($( $(#[doc = $doc:literal])* $variant:ident = $name:literal, $table:path; )+) => {
        /// Daubechies wavelet family member (periodic, orthonormal).
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Wavelet {
            $( $(#[doc = $doc])* $variant, )+
        }

        impl Wavelet {
            /// Every wavelet, in declaration order.
            pub const ALL: [Wavelet; [$($name),+].len()] = [$(Wavelet::$variant),+];

            /// The names of [`Wavelet::ALL`], in the same order.
            pub const NAMES: [&'static str; Self::ALL.len()] = [$($name),+];

            /// Its filters.
            pub const fn table(self) -> &'static WaveletTable {
                match self {
                    $( Wavelet::$variant => &$table, )+
                }
            }

            /// Its name (PyWavelets' and the scenario file's: `"db3"`).
            pub const fn name(self) -> &'static str {
                match self {
                    $( Wavelet::$variant => $name, )+
                }
            }
        }
    };
}

wavelets! {
    /// Haar: 2 taps, one vanishing moment.
    Db1 = "db1", filters::DB1;
    /// 4 taps, two vanishing moments.
    Db2 = "db2", filters::DB2;
    /// 6 taps, three vanishing moments (the default of docs/design.md §3.4).
    Db3 = "db3", filters::DB3;
    /// 8 taps, four vanishing moments.
    Db4 = "db4", filters::DB4;
}

impl Wavelet {
    /// The longest filter of the family, in taps.
    pub const MAX_TAPS: usize = {
        let mut longest = 0;
        let mut i = 0;
        while i < Self::ALL.len() {
            if Self::ALL[i].taps() > longest {
                longest = Self::ALL[i].taps();
            }
            i += 1;
        }
        longest
    };

    /// The wavelet named `name` ([`Wavelet::name`]), if any.
    pub fn from_name(name: &str) -> Option<Wavelet> {
        Self::ALL.into_iter().find(|w| w.name() == name)
    }

    /// Filter length F (2 for db1, 8 for db4).
    pub const fn taps(self) -> usize {
        self.table().dec_lo.len()
    }

    /// Low-pass analysis filter: PyWavelets `Wavelet(..).dec_lo`, rounded to f32.
    pub const fn dec_lo(self) -> &'static [f32] {
        self.table().dec_lo
    }

    /// High-pass analysis filter: PyWavelets `Wavelet(..).dec_hi`, rounded to f32.
    pub const fn dec_hi(self) -> &'static [f32] {
        self.table().dec_hi
    }
}

/// Every table's two filters have the same even, non-zero length.
const fn tables_are_well_formed() -> bool {
    let mut i = 0;
    while i < Wavelet::ALL.len() {
        let t = Wavelet::ALL[i].table();
        if t.dec_lo.len() != t.dec_hi.len() || t.dec_lo.is_empty() || t.dec_lo.len() % 2 != 0 {
            return false;
        }
        i += 1;
    }
    true
}
const _: () = assert!(tables_are_well_formed(), "a wavelet's filters differ in length or have odd length");

/// Orientation of a coefficient in the Mallat layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// The top-left `n/2^J` square (low-pass along both axes).
    Approximation,
    /// PyWavelets `cH` (`'da'`): high-pass along y (axis 0), low-pass along x; bottom-left
    /// block of its level. Responds to horizontal edges.
    Horizontal,
    /// PyWavelets `cV` (`'ad'`): low-pass along y, high-pass along x (axis 1); top-right
    /// block of its level. Responds to vertical edges.
    Vertical,
    /// PyWavelets `cD` (`'dd'`): high-pass along both axes; bottom-right block of its level.
    Diagonal,
}

/// Periodic padding, in elements, on each side of the row passes' polyphase buffers, derived
/// from the longest filter: with `h = F / 2`, the tap offsets `floor((h - k) / 2)` (analysis)
/// and `(p + k - h) / 2` (synthesis, `p + k - h` even) lie in `-floor(h / 2) ..= floor(h / 2)`,
/// so `floor(F_max / 4)` (2 for db4) covers every wavelet ([`offsets_fit`] checks each tap of
/// each wavelet at compile time).
const PAD: usize = Wavelet::MAX_TAPS / 4;
const _: () = assert!(offsets_fit(PAD), "PAD too small for a wavelet's tap offsets");

/// Whether every tap offset of every wavelet, analysis and synthesis (see [`PAD`]), lies
/// within `-pad ..= pad`.
const fn offsets_fit(pad: usize) -> bool {
    let pad = pad as isize;
    let mut i = 0;
    while i < Wavelet::ALL.len() {
        let taps = Wavelet::ALL[i].taps() as isize;
        let h = taps / 2;
        let mut k = 0;
        while k < taps {
            let analysis = (h - k).div_euclid(2);
            let (even, odd) = ((k - h).div_euclid(2), (1 + k - h).div_euclid(2));
            let synthesis = if (k - h) % 2 == 0 { even } else { odd };
            if analysis < -pad || analysis > pad || synthesis < -pad || synthesis > pad {
                return false;
            }
            k += 1;
        }
        i += 1;
    }
    true
}

/// Scratch length (f32 elements) needed by [`forward_2d`] / [`inverse_2d`] on an `n x n`
/// grid: `n * n + 2 n + 8` (saturating).
pub const fn scratch_len(n: usize) -> usize {
    n.saturating_mul(n).saturating_add(row_scratch_len(n))
}

/// The part of [`scratch_len`] past the level block: the row passes' two padded polyphase
/// rows, `2 n + 8` (saturating). The `*_split` kernels take it apart from the block.
pub const fn row_scratch_len(n: usize) -> usize {
    n.saturating_mul(2).saturating_add(4 * PAD)
}

/// Largest valid number of levels for `n = 2^m`: `m` (`floor(log2 n)` in general, 0 for
/// `n <= 1`).
pub const fn max_levels(n: usize) -> u32 {
    if n <= 1 {
        0
    } else {
        usize::BITS - 1 - n.leading_zeros()
    }
}

/// Scale `j` and orientation of the coefficient at Mallat index `(row, col)` for `J = levels`:
/// `j = 0` for the approximation and the coarsest details, `J - 1` for the finest details
/// (the `j(lambda)` of the prior, docs/design.md §3.5).
///
/// With `a = n >> J` (the approximation size), the details of scale `j` are the blocks of size
/// `b = a * 2^j` at `[b..2b) x [0..b)` (Horizontal), `[0..b) x [b..2b)` (Vertical) and
/// `[b..2b) x [b..2b)` (Diagonal); so each detail orientation of scale `j` holds `4^j * a^2`
/// coefficients. For `levels == 0` every index is the approximation. Out-of-range input
/// (`row` or `col >= n`, `levels > log2 n`) never panics: `levels` is clamped to `log2 n` and
/// such indices are reported as scale `J - 1`.
pub const fn classify(n: usize, levels: u32, row: usize, col: usize) -> (u32, Orientation) {
    let m = max_levels(n);
    let big_j = if levels > m { m } else { levels };
    if big_j == 0 {
        return (0, Orientation::Approximation);
    }
    let a = n >> big_j; // >= 1
    let mx = if row > col { row } else { col };
    if mx < a {
        return (0, Orientation::Approximation);
    }
    // floor(log2 mx) >= floor(log2 a) = m - J, since mx >= a >= 1.
    let lg = usize::BITS - 1 - mx.leading_zeros();
    let mut j = lg.saturating_sub(m - big_j);
    if j > big_j - 1 {
        j = big_j - 1;
    }
    let b = a << j;
    let orientation = if row >= b && col < b {
        Orientation::Horizontal
    } else if row < b && col >= b {
        Orientation::Vertical
    } else {
        Orientation::Diagonal
    };
    (j, orientation)
}
