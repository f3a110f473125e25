//! Carving a caller-supplied arena into the disjoint regions of a [`crate::layout::Layout`].

use crate::layout::Region;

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
