//! The shader source: the header generated from [`crate::abi`] (`generated.wgsl`) followed by
//! the hand-written kernels (`kernels.wgsl`), joined at compile time.

/// The whole WGSL module.
pub const SOURCE: &str = concat!(include_str!("generated.wgsl"), include_str!("kernels.wgsl"));

#[cfg(test)]
mod tests {
    use crate::abi::{self, Kernel, ARGS};

    #[test]
    fn the_committed_header_is_the_rendered_one() {
        assert!(
            include_str!("generated.wgsl") == abi::wgsl(),
            "{} is stale: run `cargo xtask codegen` (the declarations in src/abi.rs changed)",
            abi::GENERATED_PATH
        );
    }

    #[test]
    fn the_kernels_are_listed_in_declaration_order() {
        for (i, k) in Kernel::ALL.iter().enumerate() {
            assert_eq!(*k as usize, i, "{k:?}");
        }
    }

    #[test]
    fn every_kernel_names_a_declared_argument_struct() {
        for k in Kernel::ALL {
            assert!(ARGS.iter().any(|a| a.name == k.args()), "{k:?}: {}", k.args());
        }
    }

    #[test]
    fn the_reduction_block_is_the_cores() {
        assert_eq!(abi::BLOCK as usize, fewha_core::internals::reduce::BLOCK);
    }

    #[test]
    fn an_argument_slot_is_the_fields_in_order_then_zeros() {
        let words = abi::DotPairArgs { n: 1, a: 2, b: 3, c: 4, d: 5, partials_ab: 6, partials_cd: 7 }.words();
        assert_eq!(words, [1, 2, 3, 4, 5, 6, 7, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(abi::ArgsLayout { name: "PcgUpdateArgs", doc: "", fields: &[] }.var(), "pcg_update_args");
    }
}
