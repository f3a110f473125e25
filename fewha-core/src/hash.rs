//! A 64-bit FNV-1a hash of f32 bit patterns: the fingerprint that the equivalence checks
//! (serial, thread pool, firmware, GPU) compare step by step. Not cryptographic; identical on
//! every target.

/// FNV-1a offset basis.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// Folds the bits of `values` (little-endian bytes of each f32) into `hash`.
pub fn fold(mut hash: u64, values: &[f32]) -> u64 {
    for v in values {
        for byte in v.to_bits().to_le_bytes() {
            hash ^= byte as u64;
            hash = hash.wrapping_mul(FNV_PRIME);
        }
    }
    hash
}

/// The hash of one slice.
pub fn hash(values: &[f32]) -> u64 {
    fold(FNV_OFFSET, values)
}

#[cfg(test)]
mod tests {
    #[test]
    fn known_value() {
        // FNV-1a of the four zero bytes of 0.0f32.
        assert_eq!(super::hash(&[0.0]), 0x4d25_767f_9dce_13f5);
        assert_ne!(super::hash(&[0.0]), super::hash(&[-0.0]));
    }
}
