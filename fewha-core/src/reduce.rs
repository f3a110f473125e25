//! The one definition of every sum (docs/design.md §3.9).
//!
//! A sum over a vector is cut into blocks of [`BLOCK`] elements (a constant of the core,
//! never derived from a thread count). Each block is summed by a fixed tree: the block is
//! zero-padded to `BLOCK` values `v`, then for `s = BLOCK/2, BLOCK/4, ..., 1` every
//! `v[i] = v[i] + v[i + s]` for `i < s`; the block's sum is `v[0]`. This halving tree is what a
//! GPU workgroup reduction does, and each level is a lane-wise vector add on a CPU. The block
//! partial sums are then added sequentially in block order, starting from `0.0`.
//!
//! Products are rounded before they are added (no fused multiply-add anywhere), so every
//! executor and every target that follows this definition produces the same bits.

/// Elements per reduction block.
pub const BLOCK: usize = 256;

/// Number of blocks of a vector of `len` elements.
pub const fn block_count(len: usize) -> usize {
    len.div_ceil(BLOCK)
}

/// Sums one zero-padded block by the fixed halving tree.
#[inline]
pub fn tree_sum(v: &mut [f32; BLOCK]) -> f32 {
    let mut s = BLOCK / 2;
    while s > 0 {
        let (lo, hi) = v.split_at_mut(s);
        for (a, b) in lo.iter_mut().zip(hi.iter()) {
            *a += *b;
        }
        s /= 2;
    }
    v[0]
}

/// The halving tree from its second level on: `v` holds the `BLOCK / 2` sums
/// `v[i] + v[i + BLOCK/2]` of the first level. Each level is a new array of constant length
/// (`l[i] = v[i] + v[i + s]`, the same additions in the same order), so the compiler keeps the
/// short levels in registers: folding them in place through memory made every level reload
/// what the previous one had just stored, a store-forwarding stall per block.
#[inline]
fn tree_sum_from_half(v: &[f32; BLOCK / 2]) -> f32 {
    fn level<const S: usize, const H: usize>(v: &[f32; S]) -> [f32; H] {
        core::array::from_fn(|i| v[i] + v[i + H])
    }
    let v: [f32; 64] = level::<128, 64>(v);
    let v: [f32; 32] = level::<64, 32>(&v);
    let v: [f32; 16] = level::<32, 16>(&v);
    let v: [f32; 8] = level::<16, 8>(&v);
    let v: [f32; 4] = level::<8, 4>(&v);
    let v: [f32; 2] = level::<4, 2>(&v);
    v[0] + v[1]
}

/// The block sum of `x[i] * y[i]` over one block (at most `BLOCK` elements).
#[inline]
pub fn block_dot(x: &[f32], y: &[f32]) -> f32 {
    if let (Ok(x), Ok(y)) = (<&[f32; BLOCK]>::try_from(x), <&[f32; BLOCK]>::try_from(y)) {
        // A whole block: the products and the tree's first level in one pass (the same
        // rounded products and the same additions as `tree_sum` on them).
        const HALF: usize = BLOCK / 2;
        let v: [f32; HALF] = core::array::from_fn(|i| x[i] * y[i] + x[i + HALF] * y[i + HALF]);
        return tree_sum_from_half(&v);
    }
    let mut v = [0.0f32; BLOCK];
    for ((v, a), b) in v.iter_mut().zip(x).zip(y) {
        *v = *a * *b;
    }
    tree_sum(&mut v)
}

/// The block sum of the values of one block (at most `BLOCK` elements).
#[inline]
pub fn block_sum(x: &[f32]) -> f32 {
    if let Ok(x) = <&[f32; BLOCK]>::try_from(x) {
        // A whole block: the tree's first level read straight from `x`.
        const HALF: usize = BLOCK / 2;
        let v: [f32; HALF] = core::array::from_fn(|i| x[i] + x[i + HALF]);
        return tree_sum_from_half(&v);
    }
    let mut v = [0.0f32; BLOCK];
    for (v, a) in v.iter_mut().zip(x) {
        *v = *a;
    }
    tree_sum(&mut v)
}

/// Writes the block partials of `x . y` into `partials` (one per block).
pub fn dot_partials(x: &[f32], y: &[f32], partials: &mut [f32]) {
    for ((p, xb), yb) in partials.iter_mut().zip(x.chunks(BLOCK)).zip(y.chunks(BLOCK)) {
        *p = block_dot(xb, yb);
    }
}

/// Writes the block partials of the sum of `x` into `partials` (one per block).
pub fn sum_partials(x: &[f32], partials: &mut [f32]) {
    for (p, xb) in partials.iter_mut().zip(x.chunks(BLOCK)) {
        *p = block_sum(xb);
    }
}

/// Adds block partials sequentially in block order.
#[inline]
pub fn combine(partials: &[f32]) -> f32 {
    let mut total = 0.0f32;
    for p in partials {
        total += *p;
    }
    total
}

/// The dot product of two vectors by the core's definition.
pub fn dot(x: &[f32], y: &[f32]) -> f32 {
    let mut total = 0.0f32;
    for (xb, yb) in x.chunks(BLOCK).zip(y.chunks(BLOCK)) {
        total += block_dot(xb, yb);
    }
    total
}

/// A `side x side` block of a row-major grid: element `(i, j)` at `base + i * stride + j`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// Offset of element (0, 0).
    pub base: usize,
    /// Rows and columns of the block.
    pub side: usize,
    /// Row stride of the grid.
    pub stride: usize,
}

impl Region {
    /// Elements of the block.
    pub const fn count(&self) -> usize {
        self.side * self.side
    }

    /// Offset of the `k`-th element in row-major order.
    #[inline]
    pub const fn at(&self, k: usize) -> usize {
        self.base + (k / self.side) * self.stride + k % self.side
    }
}

/// The sum of a region of `v` by the core's definition: its elements in row-major order are
/// the vector summed (blocks of [`BLOCK`], each by the tree, then in block order). Elements
/// outside `v` count as 0 (a region is always inside its vector; this keeps the core free of
/// panics).
pub fn region_sum(v: &[f32], region: Region) -> f32 {
    let count = region.count();
    let mut total = 0.0f32;
    let mut start = 0;
    while start < count {
        let end = (start + BLOCK).min(count);
        let mut block = [0.0f32; BLOCK];
        for (slot, k) in block.iter_mut().zip(start..end) {
            *slot = v.get(region.at(k)).copied().unwrap_or(0.0);
        }
        total += tree_sum(&mut block);
        start = end;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sum of a vector by the core's definition: block sums, added in block order.
    fn sum(x: &[f32]) -> f32 {
        let mut total = 0.0f32;
        for xb in x.chunks(BLOCK) {
            total += block_sum(xb);
        }
        total
    }

    #[test]
    fn partials_then_combine_equals_dot() {
        let x: [f32; 1000] = core::array::from_fn(|i| (i as f32 * 0.37).sin());
        let y: [f32; 1000] = core::array::from_fn(|i| (i as f32 * 0.11).cos());
        let mut p = [0.0f32; 4];
        dot_partials(&x, &y, &mut p);
        assert_eq!(combine(&p).to_bits(), dot(&x, &y).to_bits());
        let exact: f64 = x.iter().zip(&y).map(|(a, b)| *a as f64 * *b as f64).sum();
        assert!((dot(&x, &y) as f64 - exact).abs() < 1e-4);
    }

    #[test]
    fn whole_blocks_take_the_tree_of_the_definition() {
        // The fused first level of a whole block gives the bits of products-then-tree.
        let x: [f32; BLOCK] = core::array::from_fn(|i| (i as f32 * 0.731).sin() * 1e3);
        let y: [f32; BLOCK] = core::array::from_fn(|i| (i as f32 * 0.173).cos() / 7.0);
        let mut v: [f32; BLOCK] = core::array::from_fn(|i| x[i] * y[i]);
        assert_eq!(block_dot(&x, &y).to_bits(), tree_sum(&mut v).to_bits());
        let mut w = x;
        assert_eq!(block_sum(&x).to_bits(), tree_sum(&mut w).to_bits());
    }

    #[test]
    fn a_region_sums_its_rows_as_one_vector() {
        // A 20 x 20 block of a 32-wide grid: 400 values in row-major order, two blocks.
        let grid: [f32; 32 * 24] = core::array::from_fn(|i| (i as f32 * 0.37).sin() * 1e3);
        let region = Region { base: 3 * 32 + 5, side: 20, stride: 32 };
        let mut rows = [0.0f32; 400];
        for (k, v) in rows.iter_mut().enumerate() {
            *v = grid[3 * 32 + 5 + (k / 20) * 32 + k % 20];
        }
        assert_eq!(region_sum(&grid, region).to_bits(), sum(&rows).to_bits());
        assert_eq!(region_sum(&grid, Region { base: 0, side: 1, stride: 32 }).to_bits(), grid[0].to_bits());
    }

    #[test]
    fn tree_order_is_the_halving_tree() {
        // Values whose sum depends on the order: the halving tree pairs i with i + 128 first.
        let mut v = [0.0f32; BLOCK];
        v[0] = 1.0e8;
        v[128] = 1.0;
        v[1] = -1.0e8;
        v[129] = 1.0;
        // (1e8 + 1) rounds to 1e8, (-1e8 + 1) rounds to -1e8 in f32: the tree gives 0.
        assert_eq!(block_sum(&v), 0.0);
    }
}
