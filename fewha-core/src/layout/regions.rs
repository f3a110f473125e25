//! The one declaration of every buffer: [`regions!`](crate::regions) turns a list of named
//! regions with their lengths into the region table of a unit (a struct of [`Region`]s taken
//! from one arena in declaration order), its carved view (a struct of slices with the same
//! field names) and the footprint names of its buffers.
//!
//! Adding a buffer to a unit is one line in its declaration (plus the kernel that uses it):
//! the layout takes it, the work view carves it and the footprint lists it.
//!
//! [`Region`]: super::Region

/// Declares the regions of one unit (see the module docs).
///
/// ```text
/// regions! {
///     /// Docs of the region table.
///     pub struct LayerRegions => LayerWork<f32>, "scratch.layer", (n: usize, max_nodes: usize) {
///         /// Docs of one buffer.
///         accumulator = n * n,
///         ...
///     }
/// }
/// ```
///
/// generates `LayerRegions` (a `Region` per field, `NAMES`, `COUNT`, `take`, `lens`,
/// `regions`, `carve`) and `LayerWork<'a>` (a `&'a mut [f32]` per field).
#[doc(hidden)]
#[macro_export]
macro_rules! regions {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident => $work:ident<$elem:ty>, $prefix:literal, ($($arg:ident: $argty:ty),* $(,)?) {
            $( $(#[$fmeta:meta])* $field:ident = $len:expr, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        $vis struct $name {
            $( $(#[$fmeta])* pub $field: $crate::layout::Region, )+
        }

        #[doc = concat!("The carved view of [`", stringify!($name), "`]: one slice per region.")]
        $vis struct $work<'a> {
            $( $(#[$fmeta])* pub $field: &'a mut [$elem], )+
        }

        #[allow(clippy::too_many_arguments)]
        impl $name {
            /// Number of regions.
            pub const COUNT: usize = [$(stringify!($field)),+].len();
            /// The footprint names of the regions, in declaration (and arena) order.
            pub const NAMES: [&'static str; Self::COUNT] = [$(concat!($prefix, ".", stringify!($field))),+];
            /// Every region empty, at offset 0.
            pub const EMPTY: Self = Self { $($field: $crate::layout::Region::EMPTY),+ };
            /// Bytes of one element.
            pub const ELEMENT_BYTES: usize = core::mem::size_of::<$elem>();
            /// The element type's name.
            pub const ELEMENT: &'static str = stringify!($elem);

            /// Takes the regions from `cursor`, in declaration order.
            pub(crate) const fn take(cursor: &mut $crate::layout::Cursor, $($arg: $argty),*) -> Self {
                // Struct-literal fields are evaluated in order: the declaration order.
                Self { $($field: cursor.take($len)),+ }
            }

            /// The lengths of the regions, in declaration order.
            pub const fn lens(&self) -> [usize; Self::COUNT] {
                [$(self.$field.len as usize),+]
            }

            /// The regions, in declaration order (an executor that places the unit in its
            /// own buffer reserves them from this list).
            pub const fn regions(&self) -> [$crate::layout::Region; Self::COUNT] {
                [$(self.$field),+]
            }

            /// Carves the regions out of `carver` (which must not have passed them).
            #[allow(dead_code)]
            pub(crate) fn carve<'a>(&self, carver: &mut $crate::arena::Carver<'a, $elem>) -> $work<'a> {
                $work { $($field: carver.take(self.$field)),+ }
            }
        }
    };
}
