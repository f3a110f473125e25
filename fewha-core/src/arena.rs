//! A [`Region`] of a caller-supplied arena, and carving an arena into the disjoint regions
//! of a [`crate::layout::Layout`]. The layout computes the regions ([`crate::layout`] names
//! them with `regions!`); this module knows nothing of it.

/// A contiguous range of one arena, in elements.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Region {
    /// First element.
    pub offset: u32,
    /// Number of elements.
    pub len: u32,
}

impl Region {
    /// The empty region at offset 0.
    pub const EMPTY: Region = Region { offset: 0, len: 0 };

    /// First element, as an index.
    pub const fn start(&self) -> usize {
        self.offset as usize
    }

    /// Number of elements, as a length.
    pub const fn count(&self) -> usize {
        self.len as usize
    }

    /// One past the last element.
    pub const fn end(&self) -> usize {
        self.offset as usize + self.len as usize
    }

    /// The region as a range.
    pub const fn range(&self) -> core::ops::Range<usize> {
        self.start()..self.end()
    }
}

/// Splits an arena into regions taken in ascending offset order.
pub struct Carver<'a, T> {
    rest: &'a mut [T],
    position: usize,
}

impl<'a, T> Carver<'a, T> {
    /// Starts at offset 0 of `arena`.
    pub fn new(arena: &'a mut [T]) -> Self {
        Self { rest: arena, position: 0 }
    }

    /// The region's elements. Regions must be taken in ascending, non-overlapping order (the
    /// layout's order); a region beyond the arena comes back short, never as a panic.
    pub fn take(&mut self, region: Region) -> &'a mut [T] {
        let rest = core::mem::take(&mut self.rest);
        let skip = region.start().saturating_sub(self.position).min(rest.len());
        let (_, rest) = rest.split_at_mut(skip);
        let len = region.count().min(rest.len());
        let (head, tail) = rest.split_at_mut(len);
        self.rest = tail;
        self.position = region.start().max(self.position) + len;
        head
    }
}

/// The region's elements of a shared arena (empty if it lies beyond the arena).
pub fn region<T>(arena: &[T], region: Region) -> &[T] {
    arena.get(region.range()).unwrap_or(&[])
}
