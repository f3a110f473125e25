//! Construction of the separable interpolation tables (docs/design.md §3.1) and the footprint check.
//!
//! A target axis of `target_n` points with spacing `target_spacing`, centred, is mapped into
//! source coordinates by `u = scale * x + shift` (the cone factor and the direction offset);
//! the source grid has `source_n` points of `source_spacing` whose index `source_axis` is the
//! coordinate 0 (`(source_n - 1) / 2` for a centred grid, `source_n / 2` for a layer with a node
//! on the axis). The fractional source position `pos = u / source_spacing + source_axis` gives
//! index `floor(pos)` and weights `1 - f`, `f`. Computed in f64 (IEEE on every target), stored
//! as u32 and f32.

use crate::operators::propagation::Axis;

/// One target axis mapped onto one source axis.
#[derive(Clone, Copy, Debug)]
pub struct AxisGeometry {
    /// Target points.
    pub target_n: usize,
    /// Target spacing, metres.
    pub target_spacing: f64,
    /// Multiplier of the target coordinate (cone factor, 1 for an NGS).
    pub scale: f64,
    /// Offset added after scaling (direction times height), metres.
    pub shift: f64,
    /// Source points.
    pub source_n: usize,
    /// Source spacing, metres.
    pub source_spacing: f64,
    /// The source index of the coordinate 0.
    pub source_axis: f64,
}

/// A square source grid: points per side, spacing (metres) and the index of the coordinate 0.
#[derive(Clone, Copy, Debug)]
pub struct SourceGrid {
    /// Points per side.
    pub n: usize,
    /// Spacing, metres.
    pub spacing: f64,
    /// The (fractional) index of the coordinate 0.
    pub axis: f64,
}

impl SourceGrid {
    /// A centred grid (a mirror's actuators).
    pub fn centred(n: usize, spacing: f64) -> Self {
        Self { n, spacing, axis: (n as f64 - 1.0) / 2.0 }
    }

    /// A layer's grid, centred or with a node on the axis.
    pub fn layer(layer: &crate::config::Layer) -> Self {
        Self { n: layer.size as usize, spacing: layer.spacing as f64, axis: layer.axis_index() }
    }
}

/// What happens to target points beyond the source grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edge {
    /// They are an error: the footprint must lie inside with one point of margin (layers).
    Inside,
    /// They see zero beyond the bilinear influence of the edge points (mirrors).
    ZeroOutside,
}

/// The footprint that did not fit: farthest coordinate and usable limit, metres.
#[derive(Clone, Copy, Debug)]
pub struct OutsideGrid {
    /// Farthest target coordinate from the source centre.
    pub extent: f64,
    /// Largest coordinate with one point of margin.
    pub limit: f64,
}

/// The x and y axes of one separable interpolation: a square target grid of `target_n` points
/// of `target_spacing`, mapped by `u = scale x + shift[axis]` onto a square source grid.
pub fn axes(
    target_n: usize,
    target_spacing: f64,
    scale: f64,
    shift: [f64; 2],
    source: SourceGrid,
) -> [AxisGeometry; 2] {
    [0, 1].map(|a| AxisGeometry {
        target_n,
        target_spacing,
        scale,
        shift: shift[a],
        source_n: source.n,
        source_spacing: source.spacing,
        source_axis: source.axis,
    })
}

impl AxisGeometry {
    fn position(&self, j: usize) -> (f64, f64) {
        let x = (j as f64 - (self.target_n as f64 - 1.0) / 2.0) * self.target_spacing;
        let u = self.scale * x + self.shift;
        (u, u / self.source_spacing + self.source_axis)
    }

    /// Writes the table (`target_n` entries each) or reports the footprint outside the grid.
    pub fn build(&self, edge: Edge, index: &mut [u32], w0: &mut [f32], w1: &mut [f32]) -> Result<(), OutsideGrid> {
        let last = self.source_n as f64 - 1.0;
        if edge == Edge::Inside {
            // The nearer edge less one point: the largest distance from the axis usable both ways.
            let limit = (self.source_axis.min(last - self.source_axis) - 1.0) * self.source_spacing;
            let mut extent = 0.0f64;
            let mut outside = false;
            for j in 0..self.target_n {
                let (u, pos) = self.position(j);
                extent = extent.max(u.abs());
                outside |= !(1.0..=last - 1.0).contains(&pos);
            }
            if outside {
                return Err(OutsideGrid { extent, limit });
            }
        }
        for j in 0..self.target_n {
            let (_, pos) = self.position(j);
            // Indices stay non-decreasing along the axis, also for points outside.
            let (i, a, b) = if pos < -1.0 {
                (0.0, 0.0, 0.0)
            } else if pos > last + 1.0 {
                (last - 1.0, 0.0, 0.0)
            } else if pos < 0.0 {
                // Between the virtual point -1 and point 0: only point 0's influence.
                (0.0, pos + 1.0, 0.0)
            } else if pos >= last {
                // Between the last point and the virtual one beyond it.
                (last - 1.0, 0.0, last + 1.0 - pos)
            } else {
                let i = libm::floor(pos).min(last - 1.0);
                let f = pos - i;
                (i, 1.0 - f, f)
            };
            index[j] = i as u32;
            w0[j] = a as f32;
            w1[j] = b as f32;
        }
        Ok(())
    }
}

/// Splits the tables' storage for one axis at entry offset `offset` of `len` entries.
pub fn axis<'a>(indices: &'a [u32], weights: &'a [f32], entries: usize, offset: usize, len: usize) -> Axis<'a> {
    Axis {
        index: &indices[offset..offset + len],
        w0: &weights[offset..offset + len],
        w1: &weights[entries + offset..entries + offset + len],
    }
}
