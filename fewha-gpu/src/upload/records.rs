//! The descriptor records in `tu` (pairs, units, layers, mask-and-weight; their word layouts
//! are [`crate::abi`]'s) and the [`Tables`] they and the plan's tables are appended to.

use super::List;
use crate::abi::{self, layer, mask, pair, unit};
use fewha_core::internals::operators::propagation::{Axis, Separable};
use fewha_core::Wavelet;

/// An offset or count as the u32 word the kernels read.
pub(super) fn at(v: usize) -> u32 {
    v as u32
}

/// For each source index `s < source_n`, the range of targets whose index is `s - 1` or `s`
/// (the targets that touch `s`, ascending; the index is non-decreasing).
fn touching(index: &[u32], source_n: usize) -> Vec<u32> {
    let mut out = Vec::with_capacity(2 * source_n);
    for s in 0..source_n as u32 {
        let start = index.partition_point(|&i| i + 1 < s);
        let end = index.partition_point(|&i| i <= s);
        out.extend([start as u32, end.max(start) as u32]);
    }
    out
}

/// A unit record: `out` (side `side`) accumulating the `count` pairs listed at `pairs`.
pub(super) fn unit_record(out: usize, side: usize, pairs: u32, count: usize) -> [u32; unit::WORDS] {
    let mut r = [0; unit::WORDS];
    r[unit::OUT] = at(out);
    r[unit::SIDE] = at(side);
    r[unit::PAIRS] = pairs;
    r[unit::COUNT] = at(count);
    r
}

/// A layer record: a grid of side `n` with `levels` wavelet levels at `offset` of its layout,
/// and the `count` pairs listed at `pairs`.
pub(super) fn layer_record(n: u32, levels: u32, offset: usize, pairs: u32, count: usize) -> [u32; layer::WORDS] {
    let mut r = [0; layer::WORDS];
    r[layer::N] = n;
    r[layer::LEVELS] = levels;
    r[layer::OFF] = at(offset);
    r[layer::PAIRS] = pairs;
    r[layer::COUNT] = at(count);
    r
}

/// A mask-and-weight record: `buffer` (`points` values) times `weight` inside the mask at
/// `mask_at`.
pub(super) fn mask_record(buffer: usize, weight: f32, points: usize, mask_at: u32) -> [u32; mask::WORDS] {
    let mut r = [0; mask::WORDS];
    r[mask::BUFFER] = at(buffer);
    r[mask::WEIGHT] = weight.to_bits();
    r[mask::POINTS] = at(points);
    r[mask::MASK] = mask_at;
    r
}

/// The two tables under construction: u32 (`tu`) and f32 (`tf`).
pub(super) struct Tables {
    pub(super) tu: Vec<u32>,
    pub(super) tf: Vec<f32>,
}

impl Tables {
    /// Appends `v` to `tu`; returns its offset.
    pub(super) fn u(&mut self, v: &[u32]) -> u32 {
        let at = self.tu.len();
        self.tu.extend_from_slice(v);
        at as u32
    }

    /// Appends `v` to `tf`; returns its offset.
    pub(super) fn f(&mut self, v: &[f32]) -> u32 {
        let at = self.tf.len();
        self.tf.extend_from_slice(v);
        at as u32
    }

    /// An axis's indices (`tu`) and two weights (`tf`).
    fn axis(&mut self, a: &Axis) -> [u32; 3] {
        [self.u(a.index), self.f(a.w0), self.f(a.w1)]
    }

    /// A pair record for `p` reading `src` (work offset), writing `tmp`; returns its offset
    /// and the x-pass extent (rows in use x target side).
    pub(super) fn pair(&mut self, p: &Separable, src: usize, tmp: usize, adjoint_in: usize) -> (u32, u32) {
        let nx = p.x.len();
        let rows = match (p.y.index.first(), p.y.index.last()) {
            (Some(&a), Some(&b)) => (a, b + 2),
            _ => (0, 0),
        };
        let mut r = [0u32; pair::WORDS];
        [r[pair::XI], r[pair::XW0], r[pair::XW1]] = self.axis(&p.x);
        [r[pair::YI], r[pair::YW0], r[pair::YW1]] = self.axis(&p.y);
        r[pair::XR] = self.u(&touching(p.x.index, p.source_n));
        r[pair::YR] = self.u(&touching(p.y.index, p.source_n));
        r[pair::SRC] = at(src);
        r[pair::SRC_N] = at(p.source_n);
        r[pair::TMP] = at(tmp);
        r[pair::NX] = at(nx);
        [r[pair::ROW_LO], r[pair::ROW_HI]] = [rows.0, rows.1];
        r[pair::ADJ_IN] = at(adjoint_in);
        (self.u(&r), (rows.1 - rows.0) * nx as u32)
    }

    /// A list of record offsets.
    pub(super) fn list(&mut self, records: &[u32]) -> List {
        List { at: self.u(records), len: records.len() as u32 }
    }
}

/// The filter block of `wavelet` in `tf`: the low-pass filter at 0 and the high-pass one at
/// [`abi::FILTER_HI`], each padded with zeros to `FILTER_HI` taps.
pub(super) fn filter_block(wavelet: Wavelet) -> [f32; abi::FILTER_WORDS as usize] {
    let (lo, hi) = (wavelet.dec_lo(), wavelet.dec_hi());
    let mut block = [0.0f32; abi::FILTER_WORDS as usize];
    let (lo_slots, hi_slots) = block.split_at_mut(abi::FILTER_HI as usize);
    for (slot, &tap) in lo_slots.iter_mut().zip(lo).chain(hi_slots.iter_mut().zip(hi)) {
        *slot = tap;
    }
    block
}

// The filter block holds every wavelet's filters (the zips above never drop a tap): a longer
// wavelet in the core is a compile error here until `abi::FILTER_HI` grows with it.
const _: () = assert!(Wavelet::MAX_TAPS <= abi::FILTER_HI as usize, "abi::FILTER_HI is shorter than a wavelet filter");

#[cfg(test)]
mod tests {
    use crate::abi;
    use fewha_core::Wavelet;

    #[test]
    fn the_filter_block_holds_the_longest_filter() {
        assert!(
            abi::FILTER_HI as usize >= Wavelet::MAX_TAPS,
            "abi::FILTER_HI = {} < {} taps of the longest wavelet",
            abi::FILTER_HI,
            Wavelet::MAX_TAPS
        );
        assert_eq!(abi::FILTER_WORDS, 2 * abi::FILTER_HI);
    }

    #[test]
    fn every_wavelet_packs_both_filters_whole_then_zeros() {
        let hi_at = abi::FILTER_HI as usize;
        for w in Wavelet::ALL {
            let block = super::filter_block(w);
            let (lo, hi) = block.split_at(hi_at);
            assert_eq!(&lo[..w.taps()], w.dec_lo(), "{w:?}");
            assert_eq!(&hi[..w.taps()], w.dec_hi(), "{w:?}");
            assert!(lo[w.taps()..].iter().chain(&hi[w.taps()..]).all(|&v| v == 0.0), "{w:?}");
        }
    }

    #[test]
    fn touching_ranges_cover_the_targets_of_each_source() {
        // Targets 0..6 with source indices 0 0 1 2 2 4 (non-decreasing).
        let index = [0u32, 0, 1, 2, 2, 4];
        let r = super::touching(&index, 6);
        let range = |s: usize| (r[2 * s] as usize, r[2 * s + 1] as usize);
        for s in 0..6u32 {
            let (a, b) = range(s as usize);
            let expected: Vec<usize> = (0..index.len()).filter(|&j| index[j] == s || index[j] + 1 == s).collect();
            assert_eq!((a..b).collect::<Vec<_>>(), expected, "source {s}");
        }
    }
}
