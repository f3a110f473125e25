//! A table of values constant on every Mallat block of the coefficient vector, the form in
//! which the plan keeps alpha D and J^-1 (docs/design.md §3.5, §3.6). Every row of one row
//! band crosses the same blocks at the same columns ([`crate::wavelet::row_band`]), so the
//! table holds per layer one row of `n` values per band: `(J + 1) n` values instead of `n^2`
//! (MAORY, 128 x 128 layers at 7 levels: 6 144 instead of 98 304 per table). The kernels read a row's values from its
//! band's row, which stays in L1, instead of streaming one table value per coefficient.

use crate::config::Config;
use crate::wavelet::{band_count, row_band};

/// Per layer (in order, from [`Config::coefficient_band_offset`]) one row of values per row
/// band.
#[derive(Clone, Copy, Debug)]
pub struct BlockConstants<'a> {
    config: &'a Config<'a>,
    values: &'a [f32],
}

impl<'a> BlockConstants<'a> {
    /// The table `values` (at least [`Config::coefficient_band_len`] of them) of `config`'s
    /// layers.
    pub fn new(config: &'a Config<'a>, values: &'a [f32]) -> Self {
        BlockConstants { config, values }
    }

    /// Layer l's band rows, band by band (empty for a layer the table does not hold).
    pub fn layer(&self, l: usize) -> &'a [f32] {
        let cfg = self.config;
        self.values.get(cfg.coefficient_band_offset(l)..cfg.coefficient_band_offset(l + 1)).unwrap_or(&[])
    }

    /// Calls `f(run, values)` for the pieces of `range` of the coefficient vector that lie in
    /// one row of a layer, in ascending order, with `run` counted from `range.start` (the
    /// indices into a slice that starts there): `values[k]` is the value of element
    /// `range.start + run.start + k`. Indices outside the layers get no call.
    #[inline]
    pub fn for_each_row(&self, range: core::ops::Range<usize>, mut f: impl FnMut(core::ops::Range<usize>, &[f32])) {
        let cfg = self.config;
        // The layer's first coefficient and first band value, both running over the layers.
        let (mut offset, mut band_offset) = (0, 0);
        for (l, layer) in cfg.layers.iter().enumerate() {
            let (n, len, levels) = (layer.size as usize, layer.len(), cfg.levels_of(l));
            let (lo, hi) = (range.start.max(offset), range.end.min(offset + len));
            if lo < hi && n > 0 {
                for row in (lo - offset) / n..=(hi - offset - 1) / n {
                    let base = offset + row * n;
                    let (start, end) = (base.max(lo), (base + n).min(hi));
                    let at = band_offset + row_band(n, levels, row) * n + (start - base);
                    if let Some(values) = self.values.get(at..at + (end - start)) {
                        f(start - range.start..end - range.start, values);
                    }
                }
            }
            offset += len;
            band_offset += band_count(levels) * n;
        }
    }

    /// The table expanded to one value per coefficient (`out` has
    /// [`Config::coefficient_len`] elements; any further ones are left as they are).
    pub fn expand_into(&self, out: &mut [f32]) {
        let len = out.len().min(self.config.coefficient_len());
        self.for_each_row(0..len, |run, values| out[run].copy_from_slice(values));
    }
}
