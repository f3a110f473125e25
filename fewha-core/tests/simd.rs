//! The `wide` row helpers equal their scalar definitions bit for bit (any length, so both
//! the eight-lane body and the scalar tail are covered, and any f32 bit pattern, NaN and
//! infinities included).
#![allow(clippy::panic, clippy::unwrap_used)]

use fewha_core::simd::{blend, blend_add, scatter_pair};
use proptest::prelude::*;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn vectors(n: usize) -> impl Strategy<Value = (Vec<f32>, Vec<f32>, Vec<f32>)> {
    let any = prop_oneof![4 => -1e3f32..1e3, 1 => any::<u32>().prop_map(f32::from_bits)];
    (prop::collection::vec(any.clone(), n), prop::collection::vec(any.clone(), n), prop::collection::vec(any, n))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn helpers_equal_the_scalar_definition((u, v, o) in (0usize..70).prop_flat_map(vectors), a in -4.0f32..4.0, b in -4.0f32..4.0) {
        let mut simd = o.clone();
        blend(&mut simd, &u, &v, a, b);
        let scalar: Vec<f32> = u.iter().zip(&v).map(|(u, v)| a * *u + b * *v).collect();
        prop_assert_eq!(bits(&simd), bits(&scalar));

        let mut simd = o.clone();
        blend_add(&mut simd, &u, &v, a, b);
        let scalar: Vec<f32> = o.iter().zip(u.iter().zip(&v)).map(|(o, (u, v))| *o + (a * *u + b * *v)).collect();
        prop_assert_eq!(bits(&simd), bits(&scalar));

        let (mut su, mut sv) = (u.clone(), v.clone());
        scatter_pair(&mut su, &mut sv, &o, a, b);
        let eu: Vec<f32> = u.iter().zip(&o).map(|(u, w)| *u + a * *w).collect();
        let ev: Vec<f32> = v.iter().zip(&o).map(|(v, w)| *v + b * *w).collect();
        prop_assert_eq!(bits(&su), bits(&eu));
        prop_assert_eq!(bits(&sv), bits(&ev));
    }
}
